//! Cyclic Jacobi (`giraf::eval::metrics::symmetric_eigen_jacobi`, the solver FID used before) against nalgebra's `SymmetricEigen`
//! on FID-like covariances (2n samples of n uniform features): time, eigenvalue agreement and
//! how well each rebuilds A = V diag(λ) Vᵀ.
use std::time::Instant;

fn main() {
    let mut s: u64 = 1;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s as f64 / u64::MAX as f64) - 0.5
    };
    for &n in &[64usize, 256, 512] {
        let k = 2 * n;
        let x: Vec<f64> = (0..k * n).map(|_| rnd()).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..k).map(|r| x[r * n + i] * x[r * n + j]).sum::<f64>() / k as f64;
            }
        }
        let t0 = Instant::now();
        let ours = giraf::eval::metrics::symmetric_eigen_jacobi(&a, n).unwrap();
        let t_ours = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let e = nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_row_slice(n, n, &a));
        let t_na = t1.elapsed().as_secs_f64();
        let mut nv: Vec<f64> = e.eigenvalues.iter().copied().collect();
        nv.sort_by(f64::total_cmp);
        let dv = ours.values.iter().zip(&nv).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let rebuild = |vals: &[f64], v: &dyn Fn(usize, usize) -> f64| {
            let mut w = 0.0f64;
            for i in 0..n {
                for j in 0..n {
                    let t: f64 = (0..n).map(|c| v(i, c) * vals[c] * v(j, c)).sum();
                    w = w.max((t - a[i * n + j]).abs());
                }
            }
            w
        };
        let r_ours = rebuild(&ours.values, &|i, c| ours.vectors[i * n + c]);
        let ev: Vec<f64> = e.eigenvalues.iter().copied().collect();
        let r_na = rebuild(&ev, &|i, c| e.eigenvectors[(i, c)]);
        println!(
            "n={n}: jacobi {t_ours:.4} s, nalgebra {t_na:.4} s ({:.1}x); max |eigenvalue diff| {dv:.2e}; rebuild jacobi {r_ours:.2e}, nalgebra {r_na:.2e}",
            t_ours / t_na
        );
    }
}
