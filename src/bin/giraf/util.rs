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

/// A progress bar on stderr for the CLI's long loops (`giraf data synth`, `giraf data
/// parahome`): indicatif's bar with rate and ETA where stderr is a terminal, nothing while it
/// runs where it is not (a log or a pipe: our own bar wrote a `\r` line per update into
/// them), and one summary line at the end either way. The trainer keeps its own log line
/// (`train::trainer`): it reports loss and learning rate at fixed steps, which is a log, not
/// a bar.
pub struct Progress {
    bar: indicatif::ProgressBar,
    label: &'static str,
}

impl Progress {
    pub fn new(label: &'static str) -> Self {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len}  {per_sec}  eta {eta}",
            )
            .expect("a valid template")
            .progress_chars("## "),
        );
        bar.set_prefix(label);
        // Drawn from the first update on, when the length is known (not as an empty "0/0").
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        Self { bar, label }
    }

    pub fn update(&self, done: usize, total: usize) {
        if self.bar.length() == Some(0) {
            self.bar.set_length(total as u64);
            self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        if done == total && !self.bar.is_finished() {
            self.bar.finish_and_clear();
            let secs = self.bar.elapsed().as_secs_f64();
            eprintln!(
                "{}: {done}/{total} in {:.0} s ({:.2}/s)",
                self.label,
                secs,
                done as f64 / secs.max(1e-9)
            );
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
