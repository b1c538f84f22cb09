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

#[cfg(test)]
mod tests {
    use super::*;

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
