//! Garbage and corrupted frames: counted, never obeyed, never fatal.

use anyhow::Result;
use tests::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn survives_garbage_and_corrupted_frames() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let mut rng = 0x2545F4914F6CDD1Du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for i in 0..10_000 {
        let len = 1 + (next() % 300) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        g.send_raw(&bytes);
        // Pace the burst so the kernel's socket buffer (not the vehicle) never drops any:
        // every datagram sent must be counted.
        if i % 100 == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
    }
    let good = g.link.encode(&attitude_target(0.0, 0.0, 0.0, 0.4));
    for i in 0..1000 {
        let mut f = good.clone();
        let k = 1 + (next() as usize % (f.len() - 1));
        f[k] ^= 1 + (next() % 255) as u8;
        g.send_raw(&f);
        if i % 100 == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
    }
    // Still heartbeating, still finite.
    g.drain().await;
    g.heartbeat().await?;
    let p = g.local_position().await?;
    assert!(p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
    assert_eq!(p.z, 0.0, "on the ground: no corrupted frame was obeyed");
    let summary = v.stop().await?;
    assert!(summary.link.bad_datagrams >= 10_000, "{:?}", summary.link);
    assert_eq!(summary.counters.setpoints_accepted, 0);
    Ok(())
}
