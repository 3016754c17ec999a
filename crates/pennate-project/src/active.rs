//! The problem file's `[active]` (the active tension model) and
//! `[activation]` (activation over time) tables, checked with the key named,
//! and their translation into `pennate_mech`'s [`ActiveModel`] and the levels
//! of a quasi-static sequence (docs/problem-file.md).
//!
//! ```toml
//! [active]
//! model = "hill"            # or "hunter" (default): t_ref, beta, hill, c50, ca
//! sigma_max = 0.25          # MPa
//! optimal_stretch = 1.05
//! max_velocity = 10.0       # optimal lengths per s (optional: force–velocity)
//! [activation]
//! waveform = "twitch"       # or table = [[0.0, 0.0], [0.05, 1.0], …] (time s, value)
//! peak_time = 0.05          # s
//! duration = 0.25           # s
//! steps = 10                # states at 0, 0.025, … 0.25 s
//! ```

use anyhow::{Result, anyhow, bail};
use pennate_mech::history::{ActivationHistory, HistoryError, Signal, Table, TimeSignal, Waveform};
use pennate_mech::{ActiveModel, ActiveTension, HillMuscle, Level};
use serde::{Deserialize, Serialize};

/// `[active]`: the active fibre tension. Hunter (default):
/// `T_a = t_ref (1 + beta (λ − 1)) Ca^h / (Ca^h + c50^h)`; Hill:
/// `T_a = sigma_max · a · exp(−(λ/optimal_stretch − 1)²/gamma)`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActiveSpec {
    /// `model`: "hunter" (default) or "hill".
    pub model: Option<String>,
    /// `t_ref` (Hunter): tension at full activation and rest length (MPa).
    pub t_ref: Option<f64>,
    /// `beta` (Hunter): length dependence (default 1.45).
    pub beta: Option<f64>,
    /// `hill` (Hunter): Hill coefficient h (default 3).
    pub hill: Option<f64>,
    /// `c50` (Hunter): calcium for half activation (default 0.5).
    pub c50: Option<f64>,
    /// `ca` (Hunter): calcium reached at full load of a static solve (default 1).
    pub ca: Option<f64>,
    /// `sigma_max` (Hill): peak isometric stress (MPa).
    pub sigma_max: Option<f64>,
    /// `optimal_stretch` (Hill): fibre stretch of peak force (default 1).
    pub optimal_stretch: Option<f64>,
    /// `gamma` (Hill): shape factor of the force–length curve (default 0.45).
    pub gamma: Option<f64>,
    /// `activation` (Hill): activation reached at full load of a static solve
    /// (default 1).
    pub activation: Option<f64>,
    /// `max_velocity` (Hill): maximum shortening velocity (optimal fibre
    /// lengths per s); absent: no force–velocity factor.
    pub max_velocity: Option<f64>,
    /// `curvature` (Hill, with `max_velocity`): a/F₀ of Hill's hyperbola
    /// (default 0.25).
    pub curvature: Option<f64>,
    /// `eccentric_force` (Hill, with `max_velocity`): force ratio approached
    /// at fast lengthening (default 1.8).
    pub eccentric_force: Option<f64>,
}

impl ActiveSpec {
    /// Sets the active parameter `name` (`t_ref`, `beta`, `hill`, `c50`,
    /// `ca`, `sigma_max`, `optimal_stretch`, `gamma`, `activation`,
    /// `max_velocity`, `curvature`, `eccentric_force`) to
    /// `value`; false if the table has no such key.
    pub fn set_parameter(&mut self, name: &str, value: f64) -> bool {
        let slot = match name {
            "t_ref" => &mut self.t_ref,
            "beta" => &mut self.beta,
            "hill" => &mut self.hill,
            "c50" => &mut self.c50,
            "ca" => &mut self.ca,
            "sigma_max" => &mut self.sigma_max,
            "optimal_stretch" => &mut self.optimal_stretch,
            "gamma" => &mut self.gamma,
            "activation" => &mut self.activation,
            "max_velocity" => &mut self.max_velocity,
            "curvature" => &mut self.curvature,
            "eccentric_force" => &mut self.eccentric_force,
            _ => return false,
        };
        *slot = Some(value);
        true
    }

    /// The model the table describes, its parameters checked by the model's
    /// rules (the error names the key). `history` says whether an
    /// `[activation]` history drives it, which leaves no place for the static
    /// activation keys `ca` / `activation`.
    pub fn to_model(&self, history: bool) -> Result<ActiveModel> {
        let model = match self.model.as_deref().unwrap_or("hunter") {
            "hunter" => self.hunter()?,
            "hill" => self.hill()?,
            m => bail!("active.model `{m}`: expected `hunter` or `hill`"),
        };
        let static_key = match model {
            ActiveModel::Hunter(_) => ("ca", self.ca),
            ActiveModel::Hill(_) => ("activation", self.activation),
        };
        if history && static_key.1.is_some() {
            bail!(
                "active.{} sets the activation of a static solve; with [activation] the history gives it over time: remove active.{}",
                static_key.0,
                static_key.0
            );
        }
        model
            .validate()
            .map_err(|e| anyhow!("active.{}: {e}", e.parameter))?;
        Ok(model)
    }

    /// Keys of the other model are refused by name.
    fn refuse_keys(&self, model: &str, keys: &[(&str, bool)]) -> Result<()> {
        if let Some((k, _)) = keys.iter().find(|(_, given)| *given) {
            bail!(
                "active.{k} is not a parameter of the {model} model (set active.model, or remove the key)"
            );
        }
        Ok(())
    }

    fn hunter(&self) -> Result<ActiveModel> {
        self.refuse_keys(
            "hunter",
            &[
                ("sigma_max", self.sigma_max.is_some()),
                ("optimal_stretch", self.optimal_stretch.is_some()),
                ("gamma", self.gamma.is_some()),
                ("activation", self.activation.is_some()),
                ("max_velocity", self.max_velocity.is_some()),
                ("curvature", self.curvature.is_some()),
                ("eccentric_force", self.eccentric_force.is_some()),
            ],
        )?;
        let d = ActiveTension::default();
        let t_ref = self
            .t_ref
            .ok_or_else(|| anyhow!("missing key `active.t_ref` (expected a tension in MPa)"))?;
        Ok(ActiveTension {
            t_ref,
            beta: self.beta.unwrap_or(d.beta),
            hill: self.hill.unwrap_or(d.hill),
            c50: self.c50.unwrap_or(d.c50),
            ca: self.ca.unwrap_or(d.ca),
        }
        .into())
    }

    fn hill(&self) -> Result<ActiveModel> {
        self.refuse_keys(
            "hill",
            &[
                ("t_ref", self.t_ref.is_some()),
                ("beta", self.beta.is_some()),
                ("hill", self.hill.is_some()),
                ("c50", self.c50.is_some()),
                ("ca", self.ca.is_some()),
            ],
        )?;
        let d = HillMuscle::default();
        let sigma_max = self.sigma_max.ok_or_else(|| {
            anyhow!("missing key `active.sigma_max` (expected the peak isometric stress in MPa)")
        })?;
        if self.max_velocity.is_none() {
            for (k, given) in [
                ("curvature", self.curvature.is_some()),
                ("eccentric_force", self.eccentric_force.is_some()),
            ] {
                if given {
                    bail!(
                        "active.{k} shapes the force–velocity curve, which needs active.max_velocity (optimal lengths per s): set it, or remove active.{k}"
                    );
                }
            }
        }
        Ok(HillMuscle {
            sigma_max,
            optimal_stretch: self.optimal_stretch.unwrap_or(d.optimal_stretch),
            gamma: self.gamma.unwrap_or(d.gamma),
            activation: self.activation.unwrap_or(d.activation),
            max_velocity: self.max_velocity,
            curvature: self.curvature.unwrap_or(d.curvature),
            eccentric_force: self.eccentric_force.unwrap_or(d.eccentric_force),
        }
        .into())
    }
}

/// `[activation]`: the activation over time of a quasi-static sequence.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActivationSpec {
    /// `signal`: "activation" (default; values in [0, 1]) or "calcium"
    /// (values ≥ 0, Hunter model only).
    pub signal: Option<String>,
    /// `table`: (time s, value) pairs, times increasing.
    pub table: Option<Vec<[f64; 2]>>,
    /// `waveform`: "twitch" or "tetanus".
    pub waveform: Option<String>,
    /// `peak`: the waveform's peak value (default 1).
    pub peak: Option<f64>,
    /// `peak_time` (twitch): contraction time (s).
    pub peak_time: Option<f64>,
    /// `rise` (tetanus): rise time (s).
    pub rise: Option<f64>,
    /// `hold` (tetanus): plateau (s).
    pub hold: Option<f64>,
    /// `fall` (tetanus): fall time (s).
    pub fall: Option<f64>,
    /// `duration`: end time (s); default the table's last time or the
    /// waveform's duration.
    pub duration: Option<f64>,
    /// `steps`: time steps of equal length over [0, duration] (steps + 1
    /// states); default the table's times, or 20 for a waveform.
    pub steps: Option<usize>,
    /// `times`: the solve times (s), instead of `steps`.
    pub times: Option<Vec<f64>>,
    /// `load`: (time s, load fraction) pairs for every boundary load and
    /// prescribed displacement (default 1 throughout).
    pub load: Option<Vec<[f64; 2]>>,
}

/// The sequence a problem file's `[activation]` describes: the solve times
/// and the level (load fraction, activation factor) at each.
#[derive(Clone, Debug, PartialEq)]
pub struct SequencePlan {
    /// Solve times (s), increasing.
    pub times: Vec<f64>,
    /// The level at each time.
    pub levels: Vec<Level>,
}

/// `key: message`, with the entry's index where one is to blame.
fn keyed(key: &str, e: HistoryError) -> anyhow::Error {
    match e.entry {
        Some(i) => anyhow!("{key}[{i}]: {}", e.message),
        None => anyhow!("{key}: {}", e.message),
    }
}

impl ActivationSpec {
    /// The history and its solve times, every key checked (the error names it).
    pub fn plan(&self, model: &ActiveModel) -> Result<SequencePlan> {
        let signal = match self.signal.as_deref().unwrap_or("activation") {
            "activation" => Signal::Activation,
            "calcium" => Signal::Calcium,
            s => bail!("activation.signal `{s}`: expected `activation` or `calcium`"),
        };
        let range = match signal {
            Signal::Activation => (0.0, 1.0),
            Signal::Calcium => (0.0, f64::INFINITY),
        };
        let (source, own_times, default_duration) = self.source(range)?;
        let load = match &self.load {
            None => None,
            Some(l) => Some(TimeSignal::Table(
                Table::new(l, (f64::NEG_INFINITY, f64::INFINITY))
                    .map_err(|e| keyed("activation.load", e))?,
            )),
        };
        let times = self.times(own_times, default_duration)?;
        let history = ActivationHistory {
            signal,
            activation: source,
            load,
        };
        let levels = history
            .levels(model, &times)
            .map_err(|e| keyed("activation", e))?;
        Ok(SequencePlan { times, levels })
    }

    /// The activation source (table or waveform), the table's own times and
    /// the default duration.
    fn source(&self, range: (f64, f64)) -> Result<(TimeSignal, Option<Vec<f64>>, f64)> {
        match (&self.table, self.waveform.as_deref()) {
            (Some(t), None) => {
                for k in ["peak", "peak_time", "rise", "hold", "fall"] {
                    if self.waveform_key(k).is_some() {
                        bail!(
                            "activation.{k} belongs to a waveform; a table gives the values itself"
                        );
                    }
                }
                let table = Table::new(t, range).map_err(|e| keyed("activation.table", e))?;
                let times = table.times().to_vec();
                let end = *times.last().unwrap_or(&0.0);
                Ok((TimeSignal::Table(table), Some(times), end))
            }
            (None, Some(w)) => {
                let peak = self.peak.unwrap_or(1.0);
                let need = |k: &str| {
                    self.waveform_key(k).ok_or_else(|| {
                        anyhow!("activation.waveform `{w}` needs `activation.{k}` (s)")
                    })
                };
                let wave = match w {
                    "twitch" => Waveform::Twitch {
                        peak_time: need("peak_time")?,
                        peak,
                    },
                    "tetanus" => Waveform::Tetanus {
                        rise: need("rise")?,
                        hold: need("hold")?,
                        fall: need("fall")?,
                        peak,
                    },
                    other => bail!("activation.waveform `{other}`: expected `twitch` or `tetanus`"),
                };
                wave.check(range).map_err(|e| keyed("activation", e))?;
                Ok((TimeSignal::Waveform(wave), None, wave.duration()))
            }
            (Some(_), Some(_)) => bail!("activation: give `table` or `waveform`, not both"),
            (None, None) => bail!(
                "activation: give a `table = [[time, value], …]` or a `waveform = \"twitch\" | \"tetanus\"`"
            ),
        }
    }

    fn waveform_key(&self, k: &str) -> Option<f64> {
        match k {
            "peak" => self.peak,
            "peak_time" => self.peak_time,
            "rise" => self.rise,
            "hold" => self.hold,
            _ => self.fall,
        }
    }

    /// The solve times: `times`, or `steps` over [0, duration], or the table's.
    fn times(&self, own: Option<Vec<f64>>, default_duration: f64) -> Result<Vec<f64>> {
        if let Some(d) = self.duration
            && !(d.is_finite() && d > 0.0)
        {
            bail!("activation.duration = {d}: expected a positive time (s)");
        }
        let duration = self.duration.unwrap_or(default_duration);
        let times = match (&self.times, self.steps) {
            (Some(_), Some(_)) => bail!("activation: give `times` or `steps`, not both"),
            (Some(t), None) => t.clone(),
            (None, Some(0)) => bail!("activation.steps = 0: expected at least 1 time step"),
            (None, Some(n)) => (0..=n).map(|k| duration * k as f64 / n as f64).collect(),
            (None, None) => match own {
                Some(t) if self.duration.is_none() => t,
                _ => (0..=20).map(|k| duration * k as f64 / 20.0).collect(),
            },
        };
        if times.is_empty() {
            bail!("activation.times is empty: give at least one time (s)");
        }
        pennate_mech::history::check_times(&times).map_err(|e| keyed("activation.times", e))?;
        Ok(times)
    }
}
