//! Small helpers the commands share.
use giraf::{Error, Result};

pub fn training_device(name: &str) -> Result<burn::tensor::Device> {
    match name {
        "cpu" => Ok(burn::tensor::Device::flex()),
        #[cfg(feature = "native-gpu")]
        "wgpu" => Ok(burn::tensor::Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(feature = "native-cuda")]
        "cuda" => Ok(burn::tensor::Device::cuda(0)),
        "wgpu" => Err(Error::invalid("--device wgpu needs a build with `--features native-gpu`")),
        "cuda" => Err(Error::invalid("--device cuda needs a build with `--features native-cuda`")),
        other => Err(Error::invalid(format!("--device {other:?}: expected cpu, wgpu or cuda"))),
    }
}

/// The `--object` help, listing the catalog from its table.
pub fn object_help() -> String {
    let names: Vec<&str> = giraf::object::CATEGORIES.iter().map(|c| c.name).collect();
    format!("Catalog object: {}", names.join(", "))
}

pub fn load_body(path: &std::path::Path) -> Result<giraf::body::Body> {
    giraf::body::Body::from_glb(&giraf::error::read_file(path)?, &path.display().to_string())
}

/// A one-line progress bar on stderr.
pub struct Progress {
    started: std::time::Instant,
    last: std::cell::Cell<f64>,
    label: &'static str,
}

impl Progress {
    pub fn new(label: &'static str) -> Self {
        Self { started: std::time::Instant::now(), last: std::cell::Cell::new(-1.0), label }
    }

    pub fn update(&self, done: usize, total: usize) {
        let width = 30;
        let filled = (done * width).checked_div(total).unwrap_or(width);
        let secs = self.started.elapsed().as_secs_f64();
        if done != total && secs - self.last.get() < 0.25 {
            return;
        }
        self.last.set(secs);
        let rate = done as f64 / secs.max(1e-9);
        let eta = if rate > 0.0 { (total - done) as f64 / rate } else { 0.0 };
        eprint!(
            "\r{} [{}{}] {done}/{total}  {rate:.2}/s  eta {:02}:{:02}  ",
            self.label,
            "#".repeat(filled),
            " ".repeat(width - filled),
            (eta as u64) / 60,
            (eta as u64) % 60
        );
        if done == total {
            eprintln!();
        }
    }
}

/// `f` over `items`, at most `jobs` at once, each on its own thread; results in item order.
pub fn in_parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    if jobs == 0 {
        return Err(Error::invalid("--jobs must be at least 1"));
    }
    let mut out = Vec::with_capacity(items.len());
    for chunk in items.chunks(jobs) {
        let done: Vec<Result<R>> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunk.iter().map(|item| scope.spawn(|| f(item))).collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| Err(Error::invalid("a worker thread panicked")))
                })
                .collect()
        });
        for r in done {
            out.push(r?);
        }
    }
    Ok(out)
}
