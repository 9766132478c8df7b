//! Update-throughput benchmark (stub, filled below).
