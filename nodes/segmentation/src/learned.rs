//! The learned backend: a small U-Net on tiled event windows, run with tract-onnx.
//!
//! Events are cut into windows of `unet_window_ms` (window `k` holds the events with
//! `floor(t / window) == k`, times taken in arrival order, never stepping back). Each
//! window becomes a 5-channel image (the encoding of `tools/unet/encoding.py`, which
//! trained the model): ON and OFF counts, the time of the pixel's last event in the
//! window, the age of its last event before the window, and a leaky count of its older
//! events. The sensor is cut into `unet_tile_px` squares from (0, 0); a tile with at
//! least `unet_min_tile_events` events of the window goes through the network, and each
//! of its events takes its pixel's class (argmax of the logits). Events of sparser tiles
//! are noise.
//!
//! Classes come out when a window closes (the first event of a later window, or
//! [`LearnedSegmenter::flush`]), so the backend answers up to one window late.

use crate::core::EventClass;
use crate::error::SegmentationError;
use beeline_runtime::node::NodeConfig;
use beeline_runtime::params::{ParamSet, ParamTable};
use beeline_runtime::RuntimeError;
use std::fmt;
use std::path::{Path, PathBuf};
use tract_onnx::prelude::{
    tvec, Datum, Fact, Framework, InferenceModelExt, Tensor, TypedFact, TypedModel, TypedOp,
};

/// Input channels of model v1.
pub const CHANNELS: usize = 5;
/// Output classes of model v1, in [`EventClass`] order (noise, plant, insect).
pub const CLASSES: usize = 3;
/// Time constant of channel 3 (age of the last event before the window), µs.
pub const TAU_SHORT_US: f64 = 50_000.0;
/// Time constant of channel 4 (leaky count of older events), µs.
pub const TAU_LONG_US: f64 = 1_000_000.0;
/// Counts of channels 0 and 1 saturate here.
pub const COUNT_CAP: f32 = 4.0;
/// The leaky count of channel 4 saturates here.
pub const LEAK_CAP: f32 = 32.0;

/// Which classifier the node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// The streaming classifier of [`crate::core`].
    Classical,
    /// The U-Net of this module.
    Unet,
}

/// The learned backend's parameters (README, "Learned backend").
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedSettings {
    /// Which backend the node runs.
    pub backend: Backend,
    /// The ONNX model file.
    pub model_path: PathBuf,
    /// Window length, µs.
    pub window_us: i64,
    /// Tile side, pixels (the model's input is 1 × 5 × tile × tile).
    pub tile_px: usize,
    /// Tiles with fewer events in a window are noise without inference.
    pub min_tile_events: u32,
    /// Events of one window beyond this many are dropped (and counted).
    pub max_window_events: usize,
}

/// The names of the learned backend's parameters: `backend` and `unet_*`.
pub fn is_learned_param(name: &str) -> bool {
    name == "backend" || name.starts_with("unet_")
}

/// Splits a node's parameters into the learned backend's and the rest.
pub fn split_params(all: &ParamSet) -> (ParamSet, ParamSet) {
    let mut learned = ParamSet::new();
    let mut rest = ParamSet::new();
    for (name, value) in all.iter() {
        if is_learned_param(name) {
            learned.insert(name, value.clone());
        } else {
            rest.insert(name, value.clone());
        }
    }
    (learned, rest)
}

/// Reads and validates the learned backend's parameters (only `backend` and `unet_*`
/// may be in `config`; see [`split_params`]).
pub fn from_node_config(
    config: &NodeConfig,
) -> Result<(LearnedSettings, ParamTable), RuntimeError> {
    let mut p = config.params.reader(&config.full_name());
    let backend = p
        .doc("Which classifier runs: the streaming classical one or the U-Net (tract-onnx).")
        .string_one_of("backend", "classical", &["classical", "unet"])?;
    let model_path = p
        .doc("ONNX model of the unet backend (input 1x5xTxT with T = unet_tile_px, output 1x3xTxT); relative to the working directory.")
        .string_or("unet_model_path", "nodes/segmentation/models/unet_v1.onnx")?;
    let window_ms = p
        .doc("Events are classified in windows of this length (the model was trained with 20).")
        .f64_in("unet_window_ms", 20.0, 1.0..=1000.0)?;
    let tile_px = p
        .doc("Side of the square tiles the model sees (its input shape).")
        .usize_in("unet_tile_px", 64, 8..=512)?;
    let min_tile_events = p
        .doc("Tiles with fewer events in a window skip the model: their events are noise.")
        .u32_in("unet_min_tile_events", 8, 1..=1_000_000)?;
    let max_window_events = p
        .doc("Events of one window beyond this many are dropped and counted (bounded memory in bursts).")
        .usize_in("unet_max_window_events", 2_000_000, 1..=100_000_000)?;
    let table = p.finish()?;
    Ok((
        LearnedSettings {
            backend: if backend == "unet" {
                Backend::Unet
            } else {
                Backend::Classical
            },
            model_path: PathBuf::from(model_path),
            window_us: (window_ms * 1000.0).round() as i64,
            tile_px,
            min_tile_events,
            max_window_events,
        },
        table,
    ))
}

type Plan = tract_onnx::prelude::SimplePlan<TypedFact, Box<dyn TypedOp>, TypedModel>;

/// A loaded, shape-checked and optimised U-Net.
pub struct UnetModel {
    plan: Plan,
    tile_px: usize,
    path: PathBuf,
}

impl fmt::Debug for UnetModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("UnetModel")
            .field("path", &self.path)
            .field("tile_px", &self.tile_px)
            .finish_non_exhaustive()
    }
}

fn expected_input(tile_px: usize) -> String {
    format!("[1, {CHANNELS}, {tile_px}, {tile_px}] f32")
}

impl UnetModel {
    /// Reads `path` and builds the model from its bytes.
    pub fn load(path: &Path, tile_px: usize) -> Result<Self, SegmentationError> {
        let bytes = std::fs::read(path).map_err(|e| SegmentationError::ModelMissing {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(&bytes, path, tile_px)
    }

    /// Parses an ONNX model (`path` only names it in errors) and checks that it takes one
    /// `1 × 5 × tile × tile` f32 input and gives one `1 × 3 × tile × tile` output.
    pub fn from_bytes(
        bytes: &[u8],
        path: &Path,
        tile_px: usize,
    ) -> Result<Self, SegmentationError> {
        let corrupt = |e: &dyn fmt::Display| SegmentationError::ModelCorrupt {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let shape_error = |found: String| SegmentationError::ModelShape {
            path: path.to_path_buf(),
            expected: expected_input(tile_px),
            found,
        };
        let mut reader = bytes;
        let model = tract_onnx::onnx()
            .model_for_read(&mut reader)
            .map_err(|e| corrupt(&e))?;
        if model.inputs.len() != 1 || model.outputs.len() != 1 {
            return Err(shape_error(format!(
                "{} inputs and {} outputs",
                model.inputs.len(),
                model.outputs.len()
            )));
        }
        let declared = model.input_fact(0).map_err(|e| corrupt(&e))?;
        let want = [1, CHANNELS, tile_px, tile_px];
        let found = format!("{declared:?}");
        let shape_ok =
            matches!(declared.shape.as_concrete_finite(), Ok(Some(dims)) if dims[..] == want[..]);
        let type_ok = declared.datum_type() == Some(f32::datum_type());
        if !shape_ok || !type_ok {
            return Err(shape_error(found));
        }
        let typed = model
            .into_optimized()
            .map_err(|e| shape_error(format!("{found}, which does not type-check: {e}")))?;
        let out = typed
            .output_fact(0)
            .map_err(|e| corrupt(&e))?
            .shape
            .as_concrete()
            .map(<[usize]>::to_vec);
        if out.as_deref() != Some(&[1, CLASSES, tile_px, tile_px][..]) {
            return Err(SegmentationError::ModelOutput {
                path: path.to_path_buf(),
                expected: format!("[1, {CLASSES}, {tile_px}, {tile_px}]"),
                found: format!("{out:?}"),
            });
        }
        let plan = typed.into_runnable().map_err(|e| corrupt(&e))?;
        Ok(UnetModel {
            plan,
            tile_px,
            path: path.to_path_buf(),
        })
    }

    /// The tile side the model takes.
    pub fn tile_px(&self) -> usize {
        self.tile_px
    }

    /// Logits (`3 × tile × tile`, class-major) of one input tile (`5 × tile × tile`).
    pub fn logits(&self, input: &[f32]) -> Result<Vec<f32>, SegmentationError> {
        let t = self.tile_px;
        let failed = |e: &dyn fmt::Display| SegmentationError::Inference {
            path: self.path.clone(),
            reason: e.to_string(),
        };
        let tensor = Tensor::from_shape(&[1, CHANNELS, t, t], input).map_err(|e| failed(&e))?;
        let outputs = self
            .plan
            .run(tvec!(tensor.into()))
            .map_err(|e| failed(&e))?;
        let logits = outputs
            .first()
            .ok_or_else(|| failed(&"no output"))?
            .as_slice::<f32>()
            .map_err(|e| failed(&e))?;
        Ok(logits.to_vec())
    }
}

/// Per-pixel history across windows and the current window's per-pixel sums: the
/// encoding of model v1 (pure; `tools/unet/encoding.py` is its twin).
#[derive(Debug, Clone)]
pub struct WindowEncoder {
    width: usize,
    height: usize,
    window_us: i64,
    decay: f32,
    /// Time of the pixel's last event before the current window (`i64::MIN`: none).
    t_prev: Vec<i64>,
    /// Leaky count at window `leak_k`, after that window's events.
    leak: Vec<f32>,
    leak_k: Vec<i64>,
    /// Current window: ON / OFF counts and last time minus the window start (−1: none).
    on: Vec<u32>,
    off: Vec<u32>,
    last: Vec<i64>,
    touched: Vec<usize>,
}

impl WindowEncoder {
    /// An encoder for a `width × height` sensor and windows of `window_us`.
    pub fn new(width: usize, height: usize, window_us: i64) -> Self {
        let n = width * height;
        WindowEncoder {
            width,
            height,
            window_us,
            decay: (-(window_us as f64) / TAU_LONG_US).exp() as f32,
            t_prev: vec![i64::MIN; n],
            leak: vec![0.0; n],
            leak_k: vec![0; n],
            on: vec![0; n],
            off: vec![0; n],
            last: vec![-1; n],
            touched: Vec::new(),
        }
    }

    /// Adds one event of window `k` (`t_us` within it, `x < width`, `y < height`).
    pub fn add(&mut self, k: i64, t_us: i64, x: u16, y: u16, p: u8) {
        let pix = usize::from(y) * self.width + usize::from(x);
        if self.on[pix] == 0 && self.off[pix] == 0 {
            self.touched.push(pix);
        }
        if p == 0 {
            self.off[pix] += 1;
        } else {
            self.on[pix] += 1;
        }
        let rel = t_us - k * self.window_us;
        self.last[pix] = self.last[pix].max(rel);
    }

    fn leak_at(&self, pix: usize, k: i64) -> f32 {
        let leak = self.leak[pix];
        if leak == 0.0 {
            0.0
        } else {
            leak * self.decay.powf((k - self.leak_k[pix]) as f32)
        }
    }

    /// Writes the 5 channels of the tile with corner (`x0`, `y0`) for window `k` into
    /// `out` (`5 × tile × tile`); pixels outside the sensor are 0.
    pub fn encode_tile(&self, k: i64, x0: usize, y0: usize, tile: usize, out: &mut [f32]) {
        out.fill(0.0);
        let a = k * self.window_us;
        let plane = tile * tile;
        for ty in 0..tile.min(self.height.saturating_sub(y0)) {
            for tx in 0..tile.min(self.width.saturating_sub(x0)) {
                let pix = (y0 + ty) * self.width + x0 + tx;
                let o = ty * tile + tx;
                let on = self.on[pix] as f32;
                let off = self.off[pix] as f32;
                out[o] = on.min(COUNT_CAP) / COUNT_CAP;
                out[plane + o] = off.min(COUNT_CAP) / COUNT_CAP;
                if self.last[pix] >= 0 {
                    out[2 * plane + o] =
                        ((self.last[pix] + 1) as f64 / self.window_us as f64) as f32;
                }
                if self.t_prev[pix] != i64::MIN {
                    let age = (a - self.t_prev[pix]) as f64;
                    out[3 * plane + o] = (-age / TAU_SHORT_US).exp() as f32;
                }
                out[4 * plane + o] = self.leak_at(pix, k).min(LEAK_CAP) / LEAK_CAP;
            }
        }
    }

    /// Ends window `k`: its events become history, its sums are cleared.
    pub fn close(&mut self, k: i64) {
        let a = k * self.window_us;
        for i in 0..self.touched.len() {
            let pix = self.touched[i];
            let count = (self.on[pix] + self.off[pix]) as f32;
            self.leak[pix] = self.leak_at(pix, k) + count;
            self.leak_k[pix] = k;
            self.t_prev[pix] = a + self.last[pix];
            self.on[pix] = 0;
            self.off[pix] = 0;
            self.last[pix] = -1;
        }
        self.touched.clear();
    }
}

/// One classified event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClassifiedEvent {
    /// Time as it arrived, µs.
    pub t_us: i64,
    pub x: u16,
    pub y: u16,
    pub p: u8,
    pub class: EventClass,
}

/// The learned backend's streaming state for one camera.
#[derive(Debug)]
pub struct LearnedSegmenter {
    model: UnetModel,
    encoder: WindowEncoder,
    width: usize,
    window_us: i64,
    min_tile_events: u32,
    max_window_events: usize,
    grid_x: usize,
    /// The open window, its events (arrival time, time used for windowing, x, y, p).
    k: Option<i64>,
    events: Vec<(i64, i64, u16, u16, u8)>,
    clock_us: i64,
    tile_counts: Vec<u32>,
    pixel_class: Vec<u8>,
    input: Vec<f32>,
    dropped: u64,
}

impl LearnedSegmenter {
    /// A segmenter for a `width × height` camera (events outside it must not be pushed).
    pub fn new(model: UnetModel, settings: &LearnedSettings, width: u16, height: u16) -> Self {
        let (w, h) = (usize::from(width), usize::from(height));
        let tile = model.tile_px();
        let grid_x = w.div_ceil(tile);
        let grid_y = h.div_ceil(tile);
        LearnedSegmenter {
            encoder: WindowEncoder::new(w, h, settings.window_us),
            model,
            width: w,
            window_us: settings.window_us,
            min_tile_events: settings.min_tile_events,
            max_window_events: settings.max_window_events,
            grid_x,
            k: None,
            events: Vec::new(),
            clock_us: i64::MIN,
            tile_counts: vec![0; grid_x * grid_y],
            pixel_class: vec![EventClass::Noise as u8; w * h],
            input: vec![0.0; CHANNELS * tile * tile],
            dropped: 0,
        }
    }

    /// Events dropped so far because a window held `unet_max_window_events` already.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Adds one event; the events of windows it closes are appended to `out`, in arrival
    /// order.
    pub fn push(
        &mut self,
        t_us: i64,
        x: u16,
        y: u16,
        p: u8,
        out: &mut Vec<ClassifiedEvent>,
    ) -> Result<(), SegmentationError> {
        self.clock_us = self.clock_us.max(t_us);
        let k = self.clock_us.div_euclid(self.window_us);
        if self.k.is_some_and(|open| open != k) {
            self.flush(out)?;
        }
        self.k = Some(k);
        if self.events.len() >= self.max_window_events {
            self.dropped += 1;
            return Ok(());
        }
        self.events.push((t_us, self.clock_us, x, y, p));
        Ok(())
    }

    /// Classifies the open window (if any) and appends its events to `out`.
    pub fn flush(&mut self, out: &mut Vec<ClassifiedEvent>) -> Result<(), SegmentationError> {
        let Some(k) = self.k.take() else {
            return Ok(());
        };
        let tile = self.model.tile_px();
        for &(_, t, x, y, p) in &self.events {
            self.encoder.add(k, t, x, y, p);
            self.tile_counts[usize::from(y) / tile * self.grid_x + usize::from(x) / tile] += 1;
        }
        let plane = tile * tile;
        for id in 0..self.tile_counts.len() {
            if self.tile_counts[id] < self.min_tile_events {
                continue;
            }
            let (x0, y0) = (id % self.grid_x * tile, id / self.grid_x * tile);
            self.encoder.encode_tile(k, x0, y0, tile, &mut self.input);
            let logits = self.model.logits(&self.input)?;
            let height = self.pixel_class.len() / self.width;
            for ty in 0..tile.min(height.saturating_sub(y0)) {
                for tx in 0..tile.min(self.width - x0) {
                    let o = ty * tile + tx;
                    let mut best = 0;
                    for c in 1..CLASSES {
                        if logits[c * plane + o] > logits[best * plane + o] {
                            best = c;
                        }
                    }
                    self.pixel_class[(y0 + ty) * self.width + x0 + tx] = best as u8;
                }
            }
        }
        for &(t_us, _, x, y, p) in &self.events {
            let id = usize::from(y) / tile * self.grid_x + usize::from(x) / tile;
            let class = if self.tile_counts[id] < self.min_tile_events {
                EventClass::Noise
            } else {
                match self.pixel_class[usize::from(y) * self.width + usize::from(x)] {
                    2 => EventClass::Insect,
                    1 => EventClass::Plant,
                    _ => EventClass::Noise,
                }
            };
            out.push(ClassifiedEvent {
                t_us,
                x,
                y,
                p,
                class,
            });
        }
        self.tile_counts.fill(0);
        self.encoder.close(k);
        self.events.clear();
        Ok(())
    }
}
