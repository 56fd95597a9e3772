//! Properties of the generator: exact normals against finite differences,
//! area-uniform sampling, noise statistics, determinism.

use super::*;

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// `k`-th of `n` points of the Fibonacci sphere: uniform in solid angle.
fn fibonacci(k: usize, n: usize) -> [f64; 3] {
    let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
    let rho = (1.0 - z * z).sqrt();
    let phi = k as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
    [rho * phi.cos(), rho * phi.sin(), z]
}

fn generator(shape: ShapeKind, noise: Noise, sampling: Sampling) -> Generator {
    match Generator::new(Options {
        shape,
        seed: 42,
        noise,
        sampling,
    }) {
        Ok(g) => g,
        Err(e) => panic!("valid options rejected: {e}"),
    }
}

/// Central differences have error `h^2 / 6 |p'''|`; the finest statue term
/// has `A f^3 ~ 0.001 x 120^3 ~ 2e3`, so with `h = 1e-6` truncation is
/// ~ 3e-10 and round-off ~ `eps |p| / h ~ 1e-10`, relative to tangents of
/// length >= 0.3. A tolerance of 1e-6 leaves three orders of margin and
/// still catches any wrong term (a missing groove gradient is ~ 0.1).
#[test]
fn statue_normal_and_area_match_finite_differences() {
    let s = Statue;
    let h = 1e-6;
    let at = |t: f64, p: f64| {
        s.at_direction([t.sin() * p.cos(), t.sin() * p.sin(), t.cos()])
            .position
    };
    for k in 0..2000 {
        let u = fibonacci(k, 2000);
        if u[2].abs() > 0.95 {
            continue;
        }
        let (t, p) = (u[2].acos(), u[1].atan2(u[0]));
        let dt = sub(at(t + h, p), at(t - h, p)).map(|v| v / (2.0 * h));
        let dp = sub(at(t, p + h), at(t, p - h)).map(|v| v / (2.0 * h));
        let c = cross(dt, dp);
        let n_fd = c.map(|v| v / norm(c));
        let e = s.at_direction(u);
        let err = norm(sub(e.normal, n_fd));
        assert!(
            err < 1e-6,
            "direction {u:?}: normal {:?} vs finite differences {n_fd:?}",
            e.normal
        );
        // dA = |p_t x p_p| dt dp and dOmega = sin t dt dp.
        let area_fd = norm(c) / t.sin();
        let rel = (e.area_element - area_fd).abs() / area_fd;
        assert!(
            rel < 1e-6,
            "direction {u:?}: area element {} vs {area_fd}",
            e.area_element
        );
    }
}

/// Same bound as for the statue, with the chisel texture's
/// `A f^3 = 8e-5 x 3000^3 ~ 2e6` and `h = 1e-7`: truncation ~ 3e-9.
#[test]
fn bas_relief_normal_matches_finite_differences() {
    let r = BasRelief;
    let h = 1e-7;
    for k in 0..2000 {
        let x = (k as f64 + 0.5) / 2000.0 - 0.5;
        let y = 0.7 * ((k as f64 * 0.618_033_988_749_895).fract() - 0.5);
        let hx = (r.height(x + h, y) - r.height(x - h, y)) / (2.0 * h);
        let hy = (r.height(x, y + h) - r.height(x, y - h)) / (2.0 * h);
        let m = (1.0 + hx * hx + hy * hy).sqrt();
        let n_fd = [-hx / m, -hy / m, 1.0 / m];
        let e = r.at(x, y);
        assert!(
            norm(sub(e.normal, n_fd)) < 1e-6,
            "({x}, {y}): {:?} vs {n_fd:?}",
            e.normal
        );
        assert!((e.area_element - m).abs() < 1e-6 * m);
    }
}

/// A region of the surface, by exact position.
type Region = Box<dyn Fn([f64; 3]) -> bool>;

/// Area-uniform sampling: the fraction of samples in a region equals the
/// region's share of the surface area, computed independently by
/// quadrature over a Fibonacci grid (uniform in the parameter) weighted by
/// the area element. The sample fraction is binomial: tolerance 5 standard
/// deviations `sqrt(p (1 - p) / N)`, plus 0.005 for the quadrature.
#[test]
fn sampling_is_uniform_in_area() {
    let n = 20_000u64;
    for shape in [ShapeKind::Statue, ShapeKind::BasRelief] {
        let g = generator(shape, Noise::NONE, Sampling::UNIFORM);
        // The regions are where the area element is largest (grooves,
        // steep figure flanks), so a sampler uniform in the parameter
        // instead of in area would fail by far more than the tolerance.
        let (inside, grid): (Region, Vec<Exact>) = match shape {
            ShapeKind::Statue => (
                Box::new(|p: [f64; 3]| p[2] > 0.4),
                (0..100_000)
                    .map(|k| Statue.at_direction(fibonacci(k, 100_000)))
                    .collect(),
            ),
            ShapeKind::BasRelief => (
                Box::new(|p: [f64; 3]| BasRelief.at(p[0], p[1]).area_element > 1.1),
                (0..100_000)
                    .map(|k| {
                        let x = (k as f64 + 0.5) / 100_000.0 - 0.5;
                        let y = 0.7 * ((k as f64 * 0.618_033_988_749_895).fract() - 0.5);
                        BasRelief.at(x, y)
                    })
                    .collect(),
            ),
        };
        let total: f64 = grid.iter().map(|e| e.area_element).sum();
        let part: f64 = grid
            .iter()
            .filter(|e| inside(e.position))
            .map(|e| e.area_element)
            .sum();
        let expected = part / total;
        let unweighted =
            grid.iter().filter(|e| inside(e.position)).count() as f64 / grid.len() as f64;
        let hits = g.samples(0..n).filter(|s| inside(s.exact_position)).count();
        let got = hits as f64 / n as f64;
        let tol = 5.0 * (expected * (1.0 - expected) / n as f64).sqrt() + 0.005;
        assert!(
            (got - expected).abs() < tol,
            "{shape:?}: {got} of the samples in the region, {expected} of the area (tolerance {tol}; parameter share {unweighted})"
        );
    }
}

/// The offset along the exact normal has mean 0 and standard deviation
/// `sigma_n`; the tangential offset has `E|t|^2 = 2 sigma_t^2`. Tolerances:
/// 5 standard errors (`sigma / sqrt(N)` for the mean, relative
/// `sqrt(2 / N)` for a variance over N samples, `sqrt(1 / N)` for one over
/// 2N). File normals are the exact ones rounded to f32.
#[test]
fn noise_has_the_asked_statistics() {
    let (sn, st) = (1e-3, 2e-4);
    let noise = Noise {
        sigma_normal: sn,
        sigma_tangent: st,
        normal_angle: 0.0,
    };
    let n = 20_000usize;
    for shape in [ShapeKind::Statue, ShapeKind::BasRelief] {
        let g = generator(shape, noise, Sampling::UNIFORM);
        let (mut sum, mut sum2, mut tan2) = (0.0, 0.0, 0.0);
        for s in g.samples(0..n as u64) {
            let r = sub(s.position, s.exact_position);
            let a = dot(r, s.exact_normal);
            sum += a;
            sum2 += a * a;
            let t = sub(r, s.exact_normal.map(|v| v * a));
            tan2 += dot(t, t);
            for k in 0..3 {
                assert!((s.normal[k] as f64 - s.exact_normal[k]).abs() <= 6e-8);
            }
            let exact = g.shape().exact_under(s.exact_position).map(|e| e.normal);
            assert!(exact.is_some_and(|e| norm(sub(e, s.exact_normal)) < 1e-12));
        }
        let nf = n as f64;
        assert!(
            (sum / nf).abs() < 5.0 * sn / nf.sqrt(),
            "{shape:?}: mean {}",
            sum / nf
        );
        let var_ratio = sum2 / nf / (sn * sn);
        assert!(
            (var_ratio - 1.0).abs() < 5.0 * (2.0 / nf).sqrt(),
            "{shape:?}: var ratio {var_ratio}"
        );
        let tan_ratio = tan2 / nf / (2.0 * st * st);
        assert!(
            (tan_ratio - 1.0).abs() < 5.0 * (1.0 / nf).sqrt(),
            "{shape:?}: tangential ratio {tan_ratio}"
        );
    }
}

/// Normal tilt: the angle between file and exact normal is Rayleigh
/// distributed with scale `sigma` for small `sigma`, so `E[theta^2] = 2
/// sigma^2` (to O(sigma^4)); tolerance 5 x sqrt(1 / N) relative.
#[test]
fn normal_noise_tilts_by_the_asked_angle() {
    let sigma = 0.01;
    let noise = Noise {
        normal_angle: sigma,
        ..Noise::NONE
    };
    let g = generator(ShapeKind::Statue, noise, Sampling::UNIFORM);
    let n = 20_000usize;
    let mut t2 = 0.0;
    for s in g.samples(0..n as u64) {
        let m = s.normal.map(|v| v as f64);
        assert!((norm(m) - 1.0).abs() < 1e-6);
        let c = cross(m, s.exact_normal);
        t2 += norm(c).asin().powi(2);
        assert_eq!(s.position, s.exact_position);
    }
    let ratio = t2 / n as f64 / (2.0 * sigma * sigma);
    assert!(
        (ratio - 1.0).abs() < 5.0 * (1.0 / n as f64).sqrt() + 1e-3,
        "ratio {ratio}"
    );
}

#[test]
fn samples_depend_only_on_seed_and_index() {
    let noise = Noise {
        sigma_normal: 1e-3,
        sigma_tangent: 1e-4,
        normal_angle: 0.01,
    };
    let g = generator(ShapeKind::Statue, noise, Sampling::UNIFORM);
    let whole: Vec<Sample> = g.samples(0..1000).collect();
    let mut parts: Vec<Sample> = g.samples(0..333).collect();
    parts.extend(g.samples(333..1000));
    assert_eq!(whole, parts);
    let again = generator(ShapeKind::Statue, noise, Sampling::UNIFORM);
    assert_eq!(whole, again.samples(0..1000).collect::<Vec<_>>());
    let other = Generator::new(Options {
        seed: 43,
        ..*g.options()
    });
    let other = other.map(|o| o.samples(0..1000).filter(|s| whole.contains(s)).count());
    assert!(
        matches!(other, Ok(0)),
        "another seed repeated samples: {other:?}"
    );
    let b = g.batch(10..20, true, true);
    assert_eq!(b.first_row, 10);
    assert_eq!(b.len(), 10);
    assert_eq!(b.positions[3], whole[13].position);
    assert_eq!(b.colors[3], whole[13].color);
}

#[test]
fn holes_receive_no_samples_and_stripes_modulate_density() {
    let sampling = Sampling {
        stripes: 0.9,
        stripe_period: 0.2,
        holes: 8,
    };
    let g = generator(ShapeKind::Statue, Noise::NONE, sampling);
    let (mut high, mut low) = (0u32, 0u32);
    for s in g.samples(0..20_000) {
        let d = g.density(s.exact_position);
        assert!(d > 0.0, "sample in a hole at {:?}", s.exact_position);
        // The stripe factor is 1 - 0.45 (1 + sin): near 1 at sin = -1,
        // 0.1 at sin = 1.
        if d > 0.8 {
            high += 1;
        } else if d < 0.3 {
            low += 1;
        }
    }
    // Equal heights of both bands would give equal counts without
    // modulation; with it the ratio is about 0.9 / 0.2 = 4.5 (the bands'
    // areas differ by the body's shape, hence the loose bound).
    assert!(
        high > 2 * low,
        "high-density band {high} samples, low {low}"
    );
}

/// `signed_distance_estimate` is first-order exact: for a point at distance
/// `d` along the normal it errs by at most `K d^2`, `K` of the order of the
/// surface's second derivatives, which the grooves' `2 G f^2 / w^2`
/// dominate (5.7e2 for the statue's first family, 4.5e3 for the
/// bas-relief's); `K = 5e3` bounds both.
#[test]
fn signed_distance_is_first_order_exact() {
    let noise = Noise {
        sigma_normal: 1e-5,
        ..Noise::NONE
    };
    for shape in [ShapeKind::Statue, ShapeKind::BasRelief] {
        let g = generator(shape, noise, Sampling::UNIFORM);
        for s in g.samples(0..5000) {
            let d = dot(sub(s.position, s.exact_position), s.exact_normal);
            let est = g.shape().signed_distance_estimate(s.position);
            let err = est.map(|e| (e - d).abs());
            assert!(
                err.is_some_and(|e| e <= 5e3 * d * d + 1e-13),
                "{shape:?} at {:?}: d {d}, estimate {est:?}",
                s.exact_position
            );
        }
    }
}

#[test]
fn tangent_basis_is_orthonormal() {
    for k in 0..1000 {
        let n = fibonacci(k, 1000);
        let (t1, t2) = tangent_basis(n);
        for (a, b) in [(t1, t2), (t1, n), (t2, n)] {
            assert!(dot(a, b).abs() < 1e-12);
        }
        assert!((norm(t1) - 1.0).abs() < 1e-12 && (norm(t2) - 1.0).abs() < 1e-12);
    }
    let (t1, t2) = tangent_basis([0.0, 0.0, -1.0]);
    assert!(dot(t1, t2).abs() < 1e-12 && (norm(t1) - 1.0).abs() < 1e-12);
}

#[test]
fn par_ordered_delivers_in_order_and_stops_on_error() {
    let mut seen = Vec::new();
    let r = par_ordered(
        1000,
        7,
        3,
        |r| r.clone().sum::<u64>(),
        |r, s| {
            assert_eq!(s, r.clone().sum::<u64>());
            seen.push(r.start);
            Ok(())
        },
    );
    assert!(r.is_ok());
    assert_eq!(seen, (0..1000).step_by(7).collect::<Vec<u64>>());
    let mut calls = 0;
    let r = par_ordered(
        1000,
        7,
        3,
        |r| r.start,
        |_, _| {
            calls += 1;
            if calls == 5 {
                Err(Error::Invalid("stop".into()))
            } else {
                Ok(())
            }
        },
    );
    assert!(r.is_err());
    assert_eq!(calls, 5);
}

#[test]
fn bad_options_are_rejected() {
    let base = Options {
        shape: ShapeKind::Statue,
        seed: 1,
        noise: Noise::NONE,
        sampling: Sampling::UNIFORM,
    };
    let bad_noise = Options {
        noise: Noise {
            sigma_normal: -1.0,
            ..Noise::NONE
        },
        ..base
    };
    let bad_stripes = Options {
        sampling: Sampling {
            stripes: 1.0,
            ..Sampling::UNIFORM
        },
        ..base
    };
    for o in [bad_noise, bad_stripes] {
        assert!(matches!(Generator::new(o), Err(Error::Invalid(_))));
    }
}

/// The memory bound of `par_ordered`: results alive at once (made, not yet
/// dropped by the sink) never exceed `2 x window + 1`, however many chunks.
#[test]
fn par_ordered_holds_at_most_two_waves_and_one() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    struct Live<'a>(&'a AtomicUsize);
    impl Drop for Live<'_> {
        fn drop(&mut self) {
            self.0.fetch_sub(1, Ordering::SeqCst);
        }
    }
    let live = AtomicUsize::new(0);
    let peak = AtomicUsize::new(0);
    let window = 3;
    let r = par_ordered(
        10_000,
        10,
        window,
        |_| {
            let now = live.fetch_add(1, Ordering::SeqCst) + 1;
            peak.fetch_max(now, Ordering::SeqCst);
            Live(&live)
        },
        |_, item| {
            // A slow sink, so that the producer runs ahead as far as it can.
            std::thread::sleep(std::time::Duration::from_micros(50));
            drop(item);
            Ok(())
        },
    );
    assert!(r.is_ok());
    let peak = peak.load(Ordering::SeqCst);
    assert!(peak <= 2 * window + 1, "{peak} results alive at once");
    assert_eq!(live.load(Ordering::SeqCst), 0);
}
