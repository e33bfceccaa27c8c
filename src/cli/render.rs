//! `teachless render`: what each camera of a scene sees, and the ground truth.
//!
//! The fixture is placed at random within the scene's range (from the seed) and dropped 10 mm
//! onto the table, where it settles (rapier). Writes to `--out`: for each camera a burst `NAME_KK.png` (the scene's `led.burst_frames`
//! frames with blink, vibration and noise), and `truth.json` (commanded and true joints, the
//! true LED, tool tip, fixture pose and cues in BF, and per camera its true CAHVOR model and the
//! true pixel positions of the LED and cues, and where it sees the lit LED's mirror images on
//! the glossy plate and part: `led_mirror_images`, each with `body`, `uv_px`, the virtual LED
//! and the reflection point in BF (m), `peak_dn` over the LED-off image, `disc_radius_px`,
//! `blur_px`; whether the detector finds one is the scene's `analytic.mirror_min_peak_dn`)
//! — for looking at a cell before trusting it.

use std::path::PathBuf;

use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::atomic_file::write_atomic;
use crate::sim::{CellRenderer, Scene};
use crate::vision::write_png;

/// Arguments of `teachless render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Scene file.
    #[arg(long, default_value = "scenes/glue_cell.toml")]
    pub scene: PathBuf,
    /// Commanded joints `j1,...,j6` (degrees); default: the scene's home joints.
    #[arg(long, allow_hyphen_values = true)]
    pub joints: Option<String>,
    /// Seed of every random draw (default: the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `teachless render`.
pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let scene = Scene::load(&args.scene)?;
    let seed = args.seed.unwrap_or(scene.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let q_deg: Vec<f64> = match &args.joints {
        Some(j) => j
            .split(',')
            .map(|t| {
                t.trim()
                    .parse::<f64>()
                    .with_context(|| format!("--joints: `{}` is not a number", t.trim()))
            })
            .collect::<anyhow::Result<_>>()?,
        None => scene.robot.home_joints_deg.to_vec(),
    };
    if q_deg.len() != 6 || q_deg.iter().any(|x| !x.is_finite()) {
        anyhow::bail!("--joints needs 6 finite comma-separated angles (degrees)");
    }
    let q = [q_deg[0], q_deg[1], q_deg[2], q_deg[3], q_deg[4], q_deg[5]].map(f64::to_radians);
    let twin = CellRenderer::new(scene, &mut rng)?;
    twin.robot.chain.check_limits(&q)?;
    // The operator puts the fixture down somewhere near its nominal place; it settles.
    let placed = twin.random_bf_from_pf(&mut rng);
    let bf_from_pf = crate::sim::settle_fixture(&twin.scene, &placed, 0.01)?.bf_from_pf;
    let truth = twin.truth(&q, &bf_from_pf, Some(&mut rng))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut cams = Vec::new();
    for (i, cam) in twin.cameras.iter().enumerate() {
        let draw = twin.draw_burst(&mut rng, 0.0, (0.0, 0.0));
        for (k, f) in twin.render_burst(i, &truth, &draw)?.iter().enumerate() {
            write_png(&args.out.join(format!("{}_{k:02}.png", cam.name)), f)?;
        }
        let px = |p: &nalgebra::Vector3<f64>| cam.true_model.project(p).map(|uv| [uv.x, uv.y]);
        cams.push(serde_json::json!({
            "name": cam.name,
            "true_model": cam.true_model,
            "led_px": px(&truth.led_bf),
            "cues_px": truth.cues_bf.iter().map(px).collect::<Vec<_>>(),
            "led_mirror_images": twin.led_mirror_images(i, &truth)?,
            "adapter": cam.adapter_name(),
        }));
    }
    let json = serde_json::json!({
        "seed": seed,
        "truth": truth,
        "cameras": cams,
    });
    write_atomic(
        &args.out.join("truth.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    eprintln!(
        "wrote {} cameras × {} frames and truth.json to {}",
        twin.cameras.len(),
        twin.scene.led.burst_frames,
        args.out.display()
    );
    Ok(())
}
