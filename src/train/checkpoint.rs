//! The run directory: which config it belongs to, its checkpoint (written whole or not at all,
//! and taken back from its old name when a kill fell between the two renames), and the bundle
//! of the latest weights it always is.
use std::path::Path;

use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;

use super::config::TrainConfig;
use super::plot::loss_curve_png;
use super::trainer::TrainHistory;
use crate::error::{read_file, write_file, Error, Result};
use crate::model::bundle::{weights_bytes, ModelConfig, CONFIG_FILE, STATS_FILE, WEIGHTS_FILE};
use crate::model::config::DenoiserConfig;
use crate::model::denoiser::Denoiser;
use crate::model::motion_features::MotionStats;

/// A run directory belongs to one config: refuses another, records this one (`run.json`).
pub(crate) fn claim(out: &Path, config: &TrainConfig) -> Result<()> {
    let run_file = out.join("run.json");
    if run_file.exists() {
        let prev = TrainConfig::parse(&read_file(&run_file)?, &run_file.display().to_string())?;
        if &prev != config {
            return Err(Error::invalid(format!("{} holds a run with a different config; use the same config to resume or another --out", out.display())));
        }
    }
    write_file(&run_file, &serde_json::to_vec_pretty(config).expect("config serialises"))
}

/// Whether the run directory holds a checkpoint to resume from. A run killed between the two
/// renames of [`save_checkpoint`] left only the previous checkpoint, under its old name: it is
/// taken back first.
pub(crate) fn recover(out: &Path) -> Result<bool> {
    let (ck, ck_old) = (out.join("checkpoint"), out.join("checkpoint.old"));
    if !ck.join("history.json").exists() && ck_old.join("history.json").exists() {
        let _ = std::fs::remove_dir_all(&ck);
        std::fs::rename(&ck_old, &ck).map_err(|e| Error::io(ck_old.display().to_string(), e))?;
    }
    Ok(ck.join("history.json").exists())
}

/// A checkpoint's state: the weight average (where the config keeps one), the optimiser and the
/// history; the weights are loaded into the caller's network.
pub(crate) struct Resumed {
    pub ema: Option<Denoiser>,
    pub optim: burn::optim::ModuleOptimizer,
    pub history: TrainHistory,
}

/// Loads `out/checkpoint` into `model` (which must fit it exactly) and returns the rest.
pub(crate) fn load(
    out: &Path,
    model: &mut Denoiser,
    denoiser_config: &DenoiserConfig,
    ema_decay: f64,
    base_device: &Device,
) -> Result<Resumed> {
    let ck = out.join("checkpoint");
    let mut store = BurnpackStore::from_file(ck.join(WEIGHTS_FILE));
    let r = model
        .load_from(&mut store)
        .map_err(|e| Error::asset(ck.join(WEIGHTS_FILE).display().to_string(), e.to_string()))?;
    if !r.missing.is_empty() || !r.errors.is_empty() {
        return Err(Error::asset(
            ck.join(WEIGHTS_FILE).display().to_string(),
            "checkpoint does not fit the config",
        ));
    }
    let ema = if ema_decay > 0.0 {
        let mut e = denoiser_config.init(base_device);
        let path = ck.join(EMA_FILE);
        let r = e
            .load_from(&mut BurnpackStore::from_file(&path))
            .map_err(|err| Error::asset(path.display().to_string(), err.to_string()))?;
        if !r.missing.is_empty() || !r.errors.is_empty() {
            return Err(Error::asset(
                path.display().to_string(),
                "the weight average does not fit the config",
            ));
        }
        Some(e)
    } else {
        None
    };
    let optim =
        burn::optim::AdamConfig::new().init().load(ck.join("optimizer.bpk")).map_err(|e| {
            Error::asset(ck.join("optimizer.bpk").display().to_string(), format!("{e:?}"))
        })?;
    let history = serde_json::from_slice(&read_file(ck.join("history.json"))?)
        .map_err(|e| Error::invalid(format!("{}: {e}", ck.join("history.json").display())))?;
    Ok(Resumed { ema, optim, history })
}

/// The records made when the run started (the parent of `init_from`, the fits of the intent
/// and path heads), from the run directory's config.json (written at every checkpoint) into
/// this session's `training` record.
pub(crate) fn carry_start_records(out: &Path, training: &mut serde_json::Value) -> Result<()> {
    let path = out.join(CONFIG_FILE);
    let saved: serde_json::Value = serde_json::from_slice(&read_file(&path)?)
        .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    for key in ["init_from", "intent_fit", "path_fit"] {
        if let Some(v) = saved["training"].get(key) {
            training[key] = v.clone();
        }
    }
    Ok(())
}

pub(crate) const EMA_FILE: &str = "ema.bpk";

pub(crate) fn save_checkpoint(
    out: &Path,
    model: &Denoiser,
    ema: Option<&Denoiser>,
    optim: &burn::optim::ModuleOptimizer,
    history: &TrainHistory,
    model_config: &ModelConfig,
    stats: &MotionStats,
) -> Result<()> {
    let ck = out.join("checkpoint");
    let tmp = out.join("checkpoint.tmp");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(tmp.display().to_string(), e))?;
    let weights = weights_bytes(model, &tmp.join(WEIGHTS_FILE).display().to_string())?;
    write_file(tmp.join(WEIGHTS_FILE), &weights)?;
    let weights = match ema {
        Some(e) => {
            let bytes = weights_bytes(e, &tmp.join(EMA_FILE).display().to_string())?;
            write_file(tmp.join(EMA_FILE), &bytes)?;
            bytes
        }
        None => weights,
    };
    optim.save(tmp.join("optimizer.bpk")).map_err(|e| {
        Error::io(
            tmp.join("optimizer.bpk").display().to_string(),
            std::io::Error::other(format!("{e:?}")),
        )
    })?;
    write_file(
        tmp.join("history.json"),
        &serde_json::to_vec(history).expect("history serialises"),
    )?;
    // Swap in atomically enough: a crash leaves either the old or the new checkpoint whole.
    let old = out.join("checkpoint.old");
    let _ = std::fs::remove_dir_all(&old);
    if ck.exists() {
        std::fs::rename(&ck, &old).map_err(|e| Error::io(ck.display().to_string(), e))?;
    }
    std::fs::rename(&tmp, &ck).map_err(|e| Error::io(ck.display().to_string(), e))?;
    let _ = std::fs::remove_dir_all(&old);
    // The run directory itself is a bundle of the latest weights.
    let mut mc = model_config.clone();
    mc.training["history"] = serde_json::json!({ "step": history.step, "wall_secs": history.wall_secs, "last_train_loss": history.train_loss.last(), "last_val_loss": history.val_loss.last() });
    write_file(out.join(CONFIG_FILE), &serde_json::to_vec_pretty(&mc).expect("config serialises"))?;
    write_file(out.join(STATS_FILE), &serde_json::to_vec(stats).expect("stats serialise"))?;
    write_file(out.join(WEIGHTS_FILE), &weights)?;
    write_file(
        out.join("loss_curve.png"),
        &loss_curve_png(&history.train_loss, &history.val_loss)?,
    )?;
    Ok(())
}
