//! `ca-daemon`: the collision-avoidance controller (work in progress).

fn main() {
    println!("ca-daemon: work in progress");
}
