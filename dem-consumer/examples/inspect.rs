//! Print a recording's header and force statistics:
//! `cargo run --release -p dem-consumer --example inspect -- rec.mcap`.

use protocol::{ForceUpdate, Message, MessageSource};

fn main() {
    let path = std::env::args().nth(1).expect("usage: inspect REC.mcap");
    let mut src = protocol::transport::open_source(&path).expect("open");
    let mut frames = 0u64;
    let mut max_f: f64 = 0.0;
    let mut sum_f = 0.0;
    let mut n_f = 0u64;
    while let Some(m) = src.next_message() {
        match m {
            Ok(Message::Header(h)) => println!(
                "lattice {:?}, R = {:e} m, f = {:e} N, regime {}, keyframe every {}",
                h.lattice, h.particle_radius_m, h.force_scale_n, h.regime, h.keyframe_interval
            ),
            Ok(Message::Forces(f)) => {
                frames += 1;
                let v: Vec<[f64; 3]> = match f.forces {
                    ForceUpdate::Keyframe { force_n } => force_n,
                    ForceUpdate::Sparse { force_n, .. } => force_n,
                };
                for x in v {
                    let m = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
                    max_f = max_f.max(m);
                    sum_f += m;
                    n_f += 1;
                }
            }
            Ok(_) => {}
            Err(e) => {
                println!("error: {e}");
                break;
            }
        }
    }
    println!(
        "{frames} frames, max |F| = {max_f:e} N, mean listed |F| = {:e} N",
        sum_f / n_f.max(1) as f64
    );
}
