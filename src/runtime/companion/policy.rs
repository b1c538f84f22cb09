//! The re-plan policy: pure functions of the conditions a plan was made for, the current
//! ones and the thresholds (`DS_RP_*`), returning a typed reason.

/// Conditions a plan is made for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// Reference wind speed `V_R`, m/s.
    pub v_ref_mps: f64,
    /// Shear exponent `p`.
    pub exponent: f64,
    /// Solar input `I_1` (eq. 22), W.
    pub i1_w: f64,
    /// Battery state of charge 0..1 (NaN when unknown).
    pub soc: f64,
}

/// Re-plan thresholds (`DS_RP_VR`, `DS_RP_P`, `DS_RP_SUN`, `DS_RP_SOC`, `DS_RP_CYC`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// `V_R` change, m/s.
    pub v_ref_mps: f64,
    /// `p` change.
    pub exponent: f64,
    /// Relative `I_1` change (of at least 5 W).
    pub sun_frac: f64,
    /// State-of-charge change.
    pub soc: f64,
    /// Cycles flown since the last plan.
    pub cycles: f64,
}

/// Why a new plan is requested.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplanReason {
    /// No plan yet.
    FirstPlan,
    /// A parameter the plan depends on changed.
    SettingsChanged,
    /// `V_R` moved.
    WindSpeed {
        /// Planned for, m/s.
        from: f64,
        /// Now, m/s.
        to: f64,
    },
    /// `p` moved.
    Exponent {
        /// Planned for.
        from: f64,
        /// Now.
        to: f64,
    },
    /// `I_1` moved.
    Sun {
        /// Planned for, W.
        from: f64,
        /// Now, W.
        to: f64,
    },
    /// The state of charge moved.
    Battery {
        /// Planned for.
        from: f64,
        /// Now.
        to: f64,
    },
    /// `DS_RP_CYC` cycles flown on the same plan.
    Periodic,
}

impl ReplanReason {
    /// The conditions are those of the plan being flown (a periodic re-plan): a new plan for
    /// them must not be worse than the one it would replace.
    pub fn same_conditions(&self) -> bool {
        matches!(self, ReplanReason::Periodic)
    }
}

impl std::fmt::Display for ReplanReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            ReplanReason::FirstPlan => write!(f, "first plan"),
            ReplanReason::SettingsChanged => write!(f, "settings changed"),
            ReplanReason::WindSpeed { from, to } => write!(f, "V_R {from:.2} -> {to:.2}"),
            ReplanReason::Exponent { from, to } => write!(f, "p {from:.3} -> {to:.3}"),
            ReplanReason::Sun { from, to } => write!(f, "I1 {from:.0} -> {to:.0} W"),
            ReplanReason::Battery { from, to } => write!(f, "battery {from:.2} -> {to:.2}"),
            ReplanReason::Periodic => write!(f, "periodic"),
        }
    }
}

/// Has `I_1` moved by more than `frac` (relative to at least 5 W)?
pub fn sun_moved(i1_plan_w: f64, i1_w: f64, frac: f64) -> bool {
    (i1_w - i1_plan_w).abs() > frac * i1_plan_w.max(5.0)
}

/// Should a new plan be requested? `planned` is the conditions of the current plan (None:
/// no plan), `forced` a settings change, `cycles_since` the cycles flown on it. A non-finite
/// current value never triggers a re-plan by itself.
pub fn replan_reason(
    planned: Option<&Conditions>,
    now: &Conditions,
    forced: bool,
    cycles_since: u64,
    th: &Thresholds,
) -> Option<ReplanReason> {
    let Some(pl) = planned else {
        return Some(ReplanReason::FirstPlan);
    };
    if forced {
        return Some(ReplanReason::SettingsChanged);
    }
    if (now.v_ref_mps - pl.v_ref_mps).abs() > th.v_ref_mps {
        return Some(ReplanReason::WindSpeed {
            from: pl.v_ref_mps,
            to: now.v_ref_mps,
        });
    }
    if (now.exponent - pl.exponent).abs() > th.exponent {
        return Some(ReplanReason::Exponent {
            from: pl.exponent,
            to: now.exponent,
        });
    }
    if sun_moved(pl.i1_w, now.i1_w, th.sun_frac) {
        return Some(ReplanReason::Sun {
            from: pl.i1_w,
            to: now.i1_w,
        });
    }
    if pl.soc.is_finite() && now.soc.is_finite() && (now.soc - pl.soc).abs() > th.soc {
        return Some(ReplanReason::Battery {
            from: pl.soc,
            to: now.soc,
        });
    }
    if cycles_since as f64 >= th.cycles {
        return Some(ReplanReason::Periodic);
    }
    None
}

/// Gain hysteresis, W: a plan that is held (ready or flown) is dropped only when its gain
/// falls this far below `DS_GAINMIN`; a companion without a plan needs the full `DS_GAINMIN`.
pub const GAIN_HYSTERESIS_W: f64 = 1.0;

/// A re-plan for the conditions of the plan being held replaces it only when it is not worse
/// by more than this, W (solver noise).
pub const SAME_CONDITIONS_TOLERANCE_W: f64 = 0.05;

/// What to do with a converged plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanDecision {
    /// Fly it (replacing the held plan, if any).
    Fly {
        /// Gain over the baseline, W.
        gain_w: f64,
    },
    /// Keep the held plan: the new one is worse for the same conditions.
    KeepCurrent {
        /// The new plan's average net power, W.
        new_w: f64,
        /// The held plan's, W.
        current_w: f64,
    },
    /// Dynamic soaring gains nothing here (or there is no baseline to tell).
    NoGain {
        /// Gain over the baseline, W (None: no baseline).
        gain_w: Option<f64>,
        /// The gain that was needed, W.
        threshold_w: f64,
    },
}

/// Decide on a converged plan of average net power `new_w` against `baseline_w` (what the
/// aircraft does when the companion does nothing), with `held_w` the power of the plan held
/// now (None: none), `reason` why the plan was requested and `min_gain_w` = `DS_GAINMIN`.
pub fn judge_plan(
    new_w: f64,
    baseline_w: Option<f64>,
    held_w: Option<f64>,
    reason: Option<ReplanReason>,
    min_gain_w: f64,
) -> PlanDecision {
    if let (Some(cur), Some(r)) = (held_w, reason) {
        if r.same_conditions() && !(new_w >= cur - SAME_CONDITIONS_TOLERANCE_W) {
            return PlanDecision::KeepCurrent {
                new_w,
                current_w: cur,
            };
        }
    }
    let threshold_w = if held_w.is_some() {
        min_gain_w - GAIN_HYSTERESIS_W
    } else {
        min_gain_w
    };
    match baseline_w {
        Some(b) if new_w.is_finite() && b.is_finite() && new_w - b >= threshold_w => {
            PlanDecision::Fly { gain_w: new_w - b }
        }
        Some(b) => PlanDecision::NoGain {
            gain_w: Some(new_w - b),
            threshold_w,
        },
        None => PlanDecision::NoGain {
            gain_w: None,
            threshold_w,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn re_plan_noise_around_the_threshold_neither_engages_nor_drops_the_plan_each_time() {
        let min = 0.5;
        // Without a plan the full threshold is needed.
        assert!(matches!(
            judge_plan(10.3, Some(10.0), None, Some(ReplanReason::FirstPlan), min),
            PlanDecision::NoGain { .. }
        ));
        assert!(matches!(
            judge_plan(10.6, Some(10.0), None, Some(ReplanReason::FirstPlan), min),
            PlanDecision::Fly { .. }
        ));
        // Held: a re-plan for new wind that gains 0.3 W keeps flying (inside the band) ...
        let wind = ReplanReason::WindSpeed { from: 8.0, to: 8.5 };
        assert!(matches!(
            judge_plan(10.3, Some(10.0), Some(10.6), Some(wind), min),
            PlanDecision::Fly { .. }
        ));
        // ... one below the band stops.
        assert!(matches!(
            judge_plan(9.4, Some(10.0), Some(10.6), Some(wind), min),
            PlanDecision::NoGain { .. }
        ));
        // No baseline: nothing to beat.
        assert!(matches!(
            judge_plan(10.0, None, None, None, min),
            PlanDecision::NoGain { gain_w: None, .. }
        ));
    }

    #[test]
    fn a_worse_re_plan_for_the_same_conditions_never_replaces_the_flown_plan() {
        let d = judge_plan(
            11.0,
            Some(5.0),
            Some(12.0),
            Some(ReplanReason::Periodic),
            0.5,
        );
        assert_eq!(
            d,
            PlanDecision::KeepCurrent {
                new_w: 11.0,
                current_w: 12.0
            }
        );
        // Better, equal or within the tolerance: flown.
        for w in [12.5, 12.0, 11.97] {
            assert!(matches!(
                judge_plan(w, Some(5.0), Some(12.0), Some(ReplanReason::Periodic), 0.5),
                PlanDecision::Fly { .. }
            ));
        }
        // New conditions: the old figure is for other conditions, the new plan is flown.
        let sun = ReplanReason::Sun {
            from: 90.0,
            to: 60.0,
        };
        assert!(matches!(
            judge_plan(11.0, Some(5.0), Some(12.0), Some(sun), 0.5),
            PlanDecision::Fly { .. }
        ));
        // A NaN plan never replaces one.
        assert!(matches!(
            judge_plan(
                f64::NAN,
                Some(5.0),
                Some(12.0),
                Some(ReplanReason::Periodic),
                0.5
            ),
            PlanDecision::KeepCurrent { .. }
        ));
    }

    const TH: Thresholds = Thresholds {
        v_ref_mps: 0.4,
        exponent: 0.03,
        sun_frac: 0.15,
        soc: 0.05,
        cycles: 5.0,
    };
    const C: Conditions = Conditions {
        v_ref_mps: 8.0,
        exponent: 0.25,
        i1_w: 100.0,
        soc: 0.8,
    };

    #[test]
    fn each_condition_gives_its_own_reason_and_small_changes_none() {
        assert_eq!(
            replan_reason(None, &C, false, 0, &TH),
            Some(ReplanReason::FirstPlan)
        );
        assert_eq!(replan_reason(Some(&C), &C, false, 0, &TH), None);
        let small = Conditions {
            v_ref_mps: 8.3,
            exponent: 0.27,
            i1_w: 110.0,
            soc: 0.77,
        };
        assert_eq!(replan_reason(Some(&C), &small, false, 4, &TH), None);
        assert_eq!(
            replan_reason(Some(&C), &C, true, 0, &TH),
            Some(ReplanReason::SettingsChanged)
        );
        let v = Conditions {
            v_ref_mps: 9.0,
            ..C
        };
        assert!(matches!(
            replan_reason(Some(&C), &v, false, 0, &TH),
            Some(ReplanReason::WindSpeed { .. })
        ));
        let p = Conditions { exponent: 0.3, ..C };
        assert!(matches!(
            replan_reason(Some(&C), &p, false, 0, &TH),
            Some(ReplanReason::Exponent { .. })
        ));
        let s = Conditions { i1_w: 80.0, ..C };
        assert!(matches!(
            replan_reason(Some(&C), &s, false, 0, &TH),
            Some(ReplanReason::Sun { .. })
        ));
        let b = Conditions { soc: 0.7, ..C };
        assert!(matches!(
            replan_reason(Some(&C), &b, false, 0, &TH),
            Some(ReplanReason::Battery { .. })
        ));
        let per = replan_reason(Some(&C), &C, false, 5, &TH);
        assert_eq!(per, Some(ReplanReason::Periodic));
        assert!(per.map(|r| r.same_conditions()).unwrap_or(false));
        // An unknown state of charge never triggers.
        let nan = Conditions { soc: f64::NAN, ..C };
        assert_eq!(replan_reason(Some(&C), &nan, false, 0, &TH), None);
    }
}
