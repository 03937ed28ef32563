//! `beeline`: the Beeline ground station command line.

fn main() {
    println!("beeline {}", env!("CARGO_PKG_VERSION"));
}
