//! The disturbances of a scenario on the vehicle: sensor noise shows in the telemetry, gusts
//! move a hovering vehicle, and their parameters keep to their ranges (SIM_NOISE_*, SIM_GUST_*).

use anyhow::Result;
use mavlink::dialects::common::*;
use tests::*;

/// The x (north) positions of LOCAL_POSITION_NED over `seconds`.
async fn norths(g: &mut Gcs, seconds: f64) -> Result<Vec<f64>> {
    let until = tokio::time::Instant::now() + std::time::Duration::from_secs_f64(seconds);
    let mut xs = Vec::new();
    while tokio::time::Instant::now() < until {
        let p = g.local_position().await?;
        xs.push(p.x as f64);
    }
    Ok(xs)
}

fn std_dev(xs: &[f64]) -> f64 {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

async fn set(g: &mut Gcs, name: &str, value: f32) -> Result<f32> {
    g.send(&param_set(name, value));
    g.wait_for(2 * S, |m| match m {
        MavMessage::PARAM_VALUE(p)
            if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
        {
            Some(p.param_value)
        }
        _ => None,
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sensor_noise_shows_in_the_telemetry_and_goes_away_when_set_to_zero() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let quiet = norths(&mut g, 0.6).await?;
    assert!(
        quiet.len() > 10 && std_dev(&quiet) < 1e-6,
        "standing still, no noise"
    );
    assert_eq!(set(&mut g, "SIM_NOISE_POS", 0.1).await?, 0.1);
    g.drain().await;
    let noisy = norths(&mut g, 1.5).await?;
    let s = std_dev(&noisy);
    assert!(
        (0.06..0.14).contains(&s),
        "std {s} m over {} samples",
        noisy.len()
    );
    // The truth has not moved: the noise is in the measurement only.
    let mean = noisy.iter().sum::<f64>() / noisy.len() as f64;
    assert!(mean.abs() < 0.06, "mean {mean}");
    assert_eq!(set(&mut g, "SIM_NOISE_POS", 0.0).await?, 0.0);
    g.drain().await;
    assert!(std_dev(&norths(&mut g, 0.5).await?) < 1e-6);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gusts_push_a_hovering_vehicle_and_out_of_range_values_are_refused() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    assert_eq!(
        set(&mut g, "SIM_GUST_STD", 50.0).await?,
        0.0,
        "above its 20 m/s maximum"
    );
    assert_eq!(set(&mut g, "SIM_NOISE_ATT", -1.0).await?, 0.0);
    g.take_off_on_attitude().await?;
    // Hovering on level attitude setpoints: no position hold, so only moving air moves it.
    let drift = |a: &LOCAL_POSITION_NED_DATA, b: &LOCAL_POSITION_NED_DATA| {
        ((b.x - a.x) as f64).hypot((b.y - a.y) as f64)
    };
    let start = g.local_position().await?;
    let calm = drift(&start, &g.fly_attitude(1.5, 2.0, (0.0, 0.0, 0.0)).await?);
    assert_eq!(set(&mut g, "SIM_DRAG", 0.5).await?, 0.5);
    assert_eq!(set(&mut g, "SIM_GUST_STD", 3.0).await?, 3.0);
    assert_eq!(set(&mut g, "SIM_GUST_TAU", 0.5).await?, 0.5);
    let start = g.local_position().await?;
    let gusty = drift(&start, &g.fly_attitude(1.5, 2.0, (0.0, 0.0, 0.0)).await?);
    assert!(gusty > 5.0 * calm + 0.05, "calm {calm} m, gusty {gusty} m");
    v.stop().await?;
    Ok(())
}
