fn main() {
    println!("encircle");
}
