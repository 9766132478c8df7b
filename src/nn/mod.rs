//! Dense networks, Adam and soft target updates (f32, own kernels).
