//! Mean CIE ΔE 1976 between two linear-RGB EXR images of one camera, with
//! an optional heat map and exposed previews (the Rust twin of
//! `tools/bench/image_delta_e.py`, for machines without its Python
//! packages; `tools/bench/gpu_vs_reference.sh` runs it).
//!
//! Input: REFERENCE.exr TEST.exr; both scaled by the exposure that puts
//! the reference's 99th-percentile luminance at white, converted to CIE
//! Lab (D65); pixels black in both are left out. Output: one JSON line
//! (mean and p95 ΔE, pixels, exposure); with `--heat OUT.png [--max 5]` the
//! ΔE heat map (viridis, 0 to max); with `--previews REF.png TEST.png` the
//! two images at that exposure, sRGB. Memory: both images. One thread.

use ivga::render::color::{delta_e76, heat, linear_to_lab, linear_to_srgb8};

fn read(path: &str) -> anyhow::Result<(usize, usize, Vec<[f32; 3]>)> {
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |res, _| (res.0, vec![[0.0f32; 3]; res.0 * res.1]),
        |px: &mut (usize, Vec<[f32; 3]>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let w = px.0;
            if let Some(p) = px.1.get_mut(pos.1 * w + pos.0) {
                *p = [r, g, b];
            }
        },
    )
    .map_err(|e| anyhow::anyhow!("{path}: {e}"))?;
    let (w, px) = image.layer_data.channel_data.pixels;
    Ok((w, px.len() / w.max(1), px))
}

fn png(path: &str, w: usize, h: usize, rgb: &[[u8; 3]]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = rgb.iter().flatten().copied().collect();
    image::save_buffer(path, &bytes, w as u32, h as u32, image::ColorType::Rgb8)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        anyhow::bail!("usage: image_delta_e REF.exr TEST.exr [--heat OUT.png] [--max 5] [--previews REF.png TEST.png]");
    }
    let flag = |name: &str, k: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + k).cloned())
    };
    let full: f32 = flag("--max", 1).map_or(Ok(5.0), |s| s.parse())?;
    let (w, h, reference) = read(&args[0])?;
    let (w2, h2, test) = read(&args[1])?;
    if (w, h) != (w2, h2) {
        anyhow::bail!("{} is {w} x {h}, {} is {w2} x {h2}", args[0], args[1]);
    }
    let mut y: Vec<f32> = reference
        .iter()
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .collect();
    y.sort_by(f32::total_cmp);
    let k = 1.0 / y[(y.len() - 1) * 99 / 100].max(1e-12);
    let mut de = vec![f64::NAN; w * h];
    for (i, (a, b)) in reference.iter().zip(&test).enumerate() {
        if a.iter().chain(b).any(|c| *c != 0.0) {
            de[i] = delta_e76(
                linear_to_lab(a.map(|c| c * k)),
                linear_to_lab(b.map(|c| c * k)),
            );
        }
    }
    let mut covered: Vec<f64> = de.iter().copied().filter(|d| !d.is_nan()).collect();
    covered.sort_by(f64::total_cmp);
    let n = covered.len().max(1);
    let mean = covered.iter().sum::<f64>() / n as f64;
    let p95 = covered.get((n - 1) * 95 / 100).copied().unwrap_or(0.0);
    if let Some(out) = flag("--heat", 1) {
        let rgb: Vec<[u8; 3]> = de
            .iter()
            .map(|d| {
                if d.is_nan() {
                    [0; 3]
                } else {
                    heat(*d as f32, full)
                }
            })
            .collect();
        png(&out, w, h, &rgb)?;
    }
    if let (Some(a), Some(b)) = (flag("--previews", 1), flag("--previews", 2)) {
        for (path, img) in [(a, &reference), (b, &test)] {
            let rgb: Vec<[u8; 3]> = img
                .iter()
                .map(|p| linear_to_srgb8(p.map(|c| c * k)))
                .collect();
            png(&path, w, h, &rgb)?;
        }
    }
    println!(
        "{{\"mean_delta_e\": {mean:.4}, \"p95_delta_e\": {p95:.4}, \"pixels\": {}, \"exposure\": {k}}}",
        covered.len()
    );
    Ok(())
}
