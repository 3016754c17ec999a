//! Activation (and load) over time, for quasi-static sequences
//! ([`crate::sequence`]): a table of (time, value) pairs interpolated
//! linearly, or a named waveform.
//!
//! - **Twitch**: `a(t) = peak · (t/T) · e^(1 − t/T)`, rising to `peak` at the
//!   contraction time T and decaying after it — the twitch of Fuglevand, Winter
//!   & Patla 1993 (*J. Neurophysiol.* 70:2470, eq. 13), the critically damped
//!   response used for motor-unit twitches.
//! - **Tetanus ramp**: a trapezoid — a linear rise to `peak` over `rise`, a
//!   plateau of `hold`, a linear fall over `fall` (seconds) — the smoothed
//!   envelope of a fused tetanus, as in ramp-and-hold stimulation protocols.
//!
//! Times are in seconds; the values are an activation factor in [0, 1] or a
//! calcium level (≥ 0, in the units of the Hunter model's C50), per [`Signal`].

use crate::active::ActiveModel;
use crate::solver::Level;

/// What the activation values are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    /// The activation factor itself, in [0, 1].
    Activation,
    /// A calcium level, turned into the activation factor by the Hunter
    /// model's Ca^h/(Ca^h + C50^h).
    Calcium,
}

/// A refused history: which entry (0-based, where one is to blame) and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}{message}", entry.map(|i| format!("entry {i}: ")).unwrap_or_default())]
pub struct HistoryError {
    /// The offending entry of the table or time list.
    pub entry: Option<usize>,
    /// What is wrong, and the fix.
    pub message: String,
}

fn refuse(entry: Option<usize>, message: String) -> HistoryError {
    HistoryError { entry, message }
}

/// Checks a time list: finite, ≥ 0, strictly increasing.
pub fn check_times(times: &[f64]) -> Result<(), HistoryError> {
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() {
            return Err(refuse(Some(i), format!("time {t} is not a finite number")));
        }
        if t < 0.0 {
            return Err(refuse(Some(i), format!("time {t} s is negative")));
        }
        if i > 0 && t <= times[i - 1] {
            return Err(refuse(
                Some(i),
                format!(
                    "time {t} s does not follow {} s: times must increase strictly (sort the table)",
                    times[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

/// A piecewise-linear table of (time s, value), held constant before the
/// first and after the last time.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    times: Vec<f64>,
    values: Vec<f64>,
}

impl Table {
    /// A table from (time, value) pairs: times finite, ≥ 0 and strictly
    /// increasing, values finite and within `range` (inclusive).
    pub fn new(points: &[[f64; 2]], range: (f64, f64)) -> Result<Table, HistoryError> {
        if points.is_empty() {
            return Err(refuse(None, "the table is empty".into()));
        }
        let times: Vec<f64> = points.iter().map(|p| p[0]).collect();
        check_times(&times)?;
        for (i, p) in points.iter().enumerate() {
            let v = p[1];
            if !v.is_finite() {
                return Err(refuse(Some(i), format!("value {v} is not a finite number")));
            }
            if v < range.0 || v > range.1 {
                return Err(refuse(
                    Some(i),
                    format!("value {v} is outside [{}, {}]", range.0, range.1),
                ));
            }
        }
        Ok(Table {
            times,
            values: points.iter().map(|p| p[1]).collect(),
        })
    }

    /// The value at time `t` (linear interpolation).
    pub fn value(&self, t: f64) -> f64 {
        let k = self.times.partition_point(|&s| s <= t);
        if k == 0 {
            return self.values[0];
        }
        if k == self.times.len() {
            return self.values[k - 1];
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let (v0, v1) = (self.values[k - 1], self.values[k]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// The table's times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
}

/// A named activation waveform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Waveform {
    /// `peak · (t/T) e^(1 − t/T)` (Fuglevand et al. 1993).
    Twitch {
        /// Contraction time T (s), where the twitch peaks.
        peak_time: f64,
        /// Peak value.
        peak: f64,
    },
    /// Linear rise, plateau, linear fall (s).
    Tetanus {
        /// Rise time (s).
        rise: f64,
        /// Plateau (s).
        hold: f64,
        /// Fall time (s).
        fall: f64,
        /// Plateau value.
        peak: f64,
    },
}

impl Waveform {
    /// The value at time `t` (0 before t = 0).
    pub fn value(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        match *self {
            Waveform::Twitch { peak_time, peak } => {
                let r = t / peak_time;
                peak * r * (1.0 - r).exp()
            }
            Waveform::Tetanus {
                rise,
                hold,
                fall,
                peak,
            } => {
                if t < rise {
                    peak * t / rise
                } else if t <= rise + hold {
                    peak
                } else if t < rise + hold + fall {
                    peak * (1.0 - (t - rise - hold) / fall)
                } else {
                    0.0
                }
            }
        }
    }

    /// Where the waveform has (nearly) ended: 5 T for a twitch (5e⁻⁴ ≈ 9 % of
    /// the peak), rise + hold + fall for a tetanus.
    pub fn duration(&self) -> f64 {
        match *self {
            Waveform::Twitch { peak_time, .. } => 5.0 * peak_time,
            Waveform::Tetanus {
                rise, hold, fall, ..
            } => rise + hold + fall,
        }
    }

    /// Checks the times (finite, > 0; a tetanus's plateau ≥ 0) and that the
    /// peak lies within `range`; the error names the parameter.
    pub fn check(&self, range: (f64, f64)) -> Result<(), HistoryError> {
        let positive = |name: &str, v: f64, strict: bool| {
            if v.is_finite() && (v > 0.0 || (!strict && v == 0.0)) {
                Ok(())
            } else {
                Err(refuse(
                    None,
                    format!("{name} = {v} must be a positive time (s)"),
                ))
            }
        };
        let peak = match *self {
            Waveform::Twitch { peak_time, peak } => {
                positive("peak_time", peak_time, true)?;
                peak
            }
            Waveform::Tetanus {
                rise,
                hold,
                fall,
                peak,
            } => {
                positive("rise", rise, true)?;
                positive("hold", hold, false)?;
                positive("fall", fall, true)?;
                peak
            }
        };
        if !(peak.is_finite() && peak >= range.0 && peak <= range.1) {
            return Err(refuse(
                None,
                format!("peak = {peak} is outside [{}, {}]", range.0, range.1),
            ));
        }
        Ok(())
    }
}

/// A value over time: a table or a waveform.
#[derive(Clone, Debug, PartialEq)]
pub enum TimeSignal {
    /// Interpolated (time, value) pairs.
    Table(Table),
    /// A named waveform.
    Waveform(Waveform),
}

impl TimeSignal {
    /// The value at time `t` (s).
    pub fn value(&self, t: f64) -> f64 {
        match self {
            TimeSignal::Table(tab) => tab.value(t),
            TimeSignal::Waveform(w) => w.value(t),
        }
    }
}

/// The activation history of a sequence, and optionally the loads' (the load
/// fraction of every boundary load and prescribed displacement; 1 throughout
/// when absent).
#[derive(Clone, Debug, PartialEq)]
pub struct ActivationHistory {
    /// What the activation values are.
    pub signal: Signal,
    /// The activation (or calcium) over time.
    pub activation: TimeSignal,
    /// The load fraction over time.
    pub load: Option<TimeSignal>,
}

impl ActivationHistory {
    /// The load fraction and activation factor at each of `times` (s), for
    /// the active `model` (calcium needs the Hunter model).
    pub fn levels(&self, model: &ActiveModel, times: &[f64]) -> Result<Vec<Level>, HistoryError> {
        check_times(times)?;
        if self.signal == Signal::Calcium && model.calcium_activation(1.0).is_none() {
            return Err(refuse(
                None,
                format!(
                    "a calcium history needs the Hunter model; the {} model takes an activation in [0, 1]",
                    model.name()
                ),
            ));
        }
        Ok(times
            .iter()
            .map(|&t| {
                let v = self.activation.value(t);
                let activation = match self.signal {
                    Signal::Activation => v,
                    Signal::Calcium => model.calcium_activation(v).unwrap_or(0.0),
                };
                let load = self.load.as_ref().map_or(1.0, |l| l.value(t));
                Level { load, activation }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_interpolate_and_refuse_bad_entries() {
        let t = Table::new(&[[0.0, 0.0], [0.1, 1.0], [0.3, 0.0]], (0.0, 1.0)).unwrap();
        assert!((t.value(0.05) - 0.5).abs() < 1e-15);
        assert!((t.value(0.2) - 0.5).abs() < 1e-15);
        assert_eq!(t.value(1.0), 0.0);
        assert_eq!(t.value(0.1), 1.0);
        let bad = |p: &[[f64; 2]]| Table::new(p, (0.0, 1.0)).unwrap_err();
        assert_eq!(bad(&[[0.0, 0.0], [0.2, 1.0], [0.1, 0.0]]).entry, Some(2));
        assert!(bad(&[[-0.1, 0.0]]).message.contains("negative"));
        assert!(bad(&[[0.0, 1.2]]).message.contains("outside [0, 1]"));
        assert!(bad(&[[0.0, f64::NAN]]).message.contains("finite"));
        assert!(bad(&[[f64::NAN, 0.0]]).message.contains("finite"));
        assert!(bad(&[]).message.contains("empty"));
    }

    #[test]
    fn the_twitch_peaks_at_its_contraction_time() {
        let w = Waveform::Twitch {
            peak_time: 0.04,
            peak: 0.8,
        };
        assert!((w.value(0.04) - 0.8).abs() < 1e-15);
        assert!(w.value(0.039) < 0.8 && w.value(0.041) < 0.8);
        assert_eq!(w.value(0.0), 0.0);
        let tet = Waveform::Tetanus {
            rise: 0.1,
            hold: 0.2,
            fall: 0.1,
            peak: 1.0,
        };
        for (t, v) in [(0.05, 0.5), (0.2, 1.0), (0.35, 0.5), (0.5, 0.0)] {
            assert!((tet.value(t) - v).abs() < 1e-12, "tetanus at {t}");
        }
        assert!(tet.check((0.0, 1.0)).is_ok());
        assert!(
            Waveform::Twitch {
                peak_time: 0.0,
                peak: 1.0
            }
            .check((0.0, 1.0))
            .is_err()
        );
    }
}
