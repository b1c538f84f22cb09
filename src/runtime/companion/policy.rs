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
    /// Floor margin above `DS_HMIN` ([`super::height::floor_margin_m`]), m.
    pub margin_m: f64,
    /// Extra clearance after dives stopped by the pull-out guard ([`pull_out_lift_m`]), m.
    pub lift_m: f64,
}

/// Each stop by the pull-out guard lifts the planned cycle by the shortfall of its predicted
/// pull-out plus this, m.
pub const PULL_OUT_LIFT_STEP_M: f64 = 1.0;
/// Largest lift, m.
pub const PULL_OUT_LIFT_MAX_M: f64 = 8.0;
/// The lift halves over this much flight without another stop, s.
pub const PULL_OUT_LIFT_HALF_LIFE_S: f64 = 600.0;

/// The planning lift at flight time `t_s` of a lift `lift_m` set at `since_s` (halving every
/// [`PULL_OUT_LIFT_HALF_LIFE_S`]); 0 for non-finite input.
pub fn pull_out_lift_m(lift_m: f64, since_s: f64, t_s: f64) -> f64 {
    let age = (t_s - since_s).max(0.0);
    let l = lift_m * 0.5f64.powf(age / PULL_OUT_LIFT_HALF_LIFE_S);
    if l.is_finite() {
        l.clamp(0.0, PULL_OUT_LIFT_MAX_M)
    } else {
        0.0
    }
}

/// The lift after a stop by the pull-out guard at `t_s`: the lift decayed to then, plus the
/// predicted pull-out's shortfall below the floor, plus [`PULL_OUT_LIFT_STEP_M`], at most
/// [`PULL_OUT_LIFT_MAX_M`]. A cycle whose dive the guard stops is planned higher, instead of
/// being joined, stopped and joined again on every lap.
pub fn lift_after_pull_out_stop(
    lift_m: f64,
    since_s: f64,
    t_s: f64,
    floor_m: f64,
    pull_out_m: f64,
) -> f64 {
    let short = (floor_m - pull_out_m).max(0.0);
    let short = if short.is_finite() { short } else { 0.0 };
    (pull_out_lift_m(lift_m, since_s, t_s) + short + PULL_OUT_LIFT_STEP_M).min(PULL_OUT_LIFT_MAX_M)
}

/// A floor margin that grew by more than this since the plan was made re-plans (the plan's
/// wingtip clearance no longer holds it), m.
pub const MARGIN_REPLAN_M: f64 = 0.5;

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
    /// The pull-out guard stopped the cycle's dive: it is planned higher.
    PullOutLift {
        /// Planned with, m.
        from: f64,
        /// Now, m.
        to: f64,
    },
    /// The floor margin grew (height source or observed tracking error).
    FloorMargin {
        /// Planned for, m.
        from: f64,
        /// Now, m.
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
            ReplanReason::FloorMargin { from, to } => {
                write!(f, "floor margin {from:.1} -> {to:.1} m")
            }
            ReplanReason::PullOutLift { from, to } => {
                write!(f, "pull-out lift {from:.1} -> {to:.1} m")
            }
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
    if pl.margin_m.is_finite()
        && now.margin_m.is_finite()
        && now.margin_m > pl.margin_m + MARGIN_REPLAN_M
    {
        return Some(ReplanReason::FloorMargin {
            from: pl.margin_m,
            to: now.margin_m,
        });
    }
    if pl.lift_m.is_finite() && now.lift_m.is_finite() && now.lift_m > pl.lift_m + MARGIN_REPLAN_M {
        return Some(ReplanReason::PullOutLift {
            from: pl.lift_m,
            to: now.lift_m,
        });
    }
    if cycles_since as f64 >= th.cycles {
        return Some(ReplanReason::Periodic);
    }
    None
}

/// Shortest flight time between two full searches that re-check a warm re-plan's "gains
/// nothing", s: in lasting calm or adverse conditions the full search runs at most this often.
pub const FULL_RECHECK_MIN_S: f64 = 30.0;

/// `age_s >= min_s`, and true when either is NaN (an unknown age never suppresses a search).
fn at_least(age_s: f64, min_s: f64) -> bool {
    age_s.partial_cmp(&min_s) != Some(std::cmp::Ordering::Less)
}

/// Whether a plan request runs the full search (the cold multistart, with the warm start and
/// the atlas among its starts) rather than a fast re-plan from the warm start: always without
/// a warm start; when a warm re-plan judged that dynamic soaring gains nothing
/// (`recheck`, [`recheck_no_gain`]); and when the last full search is `every_s` of flight
/// old (`every_s` 0: never for its age). `t_s` and `last_full_s` are flight time, s.
pub fn full_search_due(
    has_warm: bool,
    recheck: bool,
    last_full_s: Option<f64>,
    t_s: f64,
    every_s: f64,
) -> bool {
    !has_warm
        || recheck
        || (every_s > 0.0 && last_full_s.is_none_or(|l| at_least(t_s - l, every_s)))
}

/// Whether a "gains nothing" verdict on a solve is checked by a full search before the
/// companion acts on it: the solve was a warm re-plan (`was_full` false), whose start can
/// lead into a poor basin when the conditions move (an identified profile, a changed wind),
/// and no full search ran in the last [`FULL_RECHECK_MIN_S`] of flight.
pub fn recheck_no_gain(was_full: bool, last_full_s: Option<f64>, t_s: f64) -> bool {
    !was_full && last_full_s.is_none_or(|l| at_least(t_s - l, FULL_RECHECK_MIN_S))
}

/// Gain hysteresis, W: a plan that is held (ready or flown) is dropped only when its gain
/// falls this far below `DS_GAINMIN`; a companion without a plan needs the full `DS_GAINMIN`.
pub const GAIN_HYSTERESIS_W: f64 = 1.0;

/// A re-plan for the conditions of the plan being held replaces it only when it is not worse
/// by more than this, W (solver noise).
pub const SAME_CONDITIONS_TOLERANCE_W: f64 = 0.05;

/// A plan's figures as judged: its average net power and the baseline (what the aircraft
/// does when the companion does nothing) in the conditions it was made for, W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figures {
    /// Average net power of the plan, W.
    pub power_w: f64,
    /// The baseline in the same conditions, W (None: none computed).
    pub baseline_w: Option<f64>,
}

impl Figures {
    /// Gain over the baseline, W.
    pub fn gain_w(&self) -> Option<f64> {
        self.baseline_w.map(|b| self.power_w - b)
    }
}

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
        /// The held plan's, carried to the new plan's conditions, W.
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

/// The held plan's power carried to the conditions of a new plan, W: the conditions a
/// periodic re-plan is made for are never exactly those of the held plan (the sun moves, the
/// estimate of the wind moves within the re-plan thresholds), and what they change moves the
/// baseline too. With both baselines known, the held power is shifted by the baseline's
/// change (first order: the held plan's figure is as sensitive to the drift as the baseline),
/// so a re-plan is compared with the held plan in the same conditions, not with a figure of
/// earlier ones. Without both, the held power as it is.
pub fn held_in_new_conditions_w(new: &Figures, held: &Figures) -> f64 {
    match (new.baseline_w, held.baseline_w) {
        (Some(bn), Some(bh)) if bn.is_finite() && bh.is_finite() => held.power_w + (bn - bh),
        _ => held.power_w,
    }
}

/// Decide on a converged plan `new` (its power and its baseline), with `held` the figures of
/// the plan held now (None: none), `reason` why the plan was requested (None: its conditions
/// are not the held plan's) and `min_gain_w` = `DS_GAINMIN`.
pub fn judge_plan(
    new: &Figures,
    held: Option<&Figures>,
    reason: Option<ReplanReason>,
    min_gain_w: f64,
) -> PlanDecision {
    let new_w = new.power_w;
    if let (Some(h), Some(r)) = (held, reason) {
        let cur = held_in_new_conditions_w(new, h);
        // NaN on either side is "not shown to be as good": the held plan stays.
        let as_good = new_w
            .partial_cmp(&(cur - SAME_CONDITIONS_TOLERANCE_W))
            .is_some_and(|o| o.is_ge());
        if r.same_conditions() && !as_good {
            return PlanDecision::KeepCurrent {
                new_w,
                current_w: cur,
            };
        }
    }
    let threshold_w = if held.is_some() {
        min_gain_w - GAIN_HYSTERESIS_W
    } else {
        min_gain_w
    };
    match new.baseline_w {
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

    fn fig(power_w: f64, baseline_w: f64) -> Figures {
        Figures {
            power_w,
            baseline_w: Some(baseline_w),
        }
    }

    #[test]
    fn a_warm_re_plans_no_gain_is_checked_by_a_full_search_at_most_every_30_s() {
        // A warm re-plan that gains nothing, long after the first plan's full search.
        assert!(recheck_no_gain(false, Some(10.0), 100.0));
        // The verdict of a full search stands.
        assert!(!recheck_no_gain(true, Some(100.0), 100.0));
        // A full search ran just now: the warm verdict stands until 30 s later.
        assert!(!recheck_no_gain(false, Some(90.0), 100.0));
        assert!(recheck_no_gain(
            false,
            Some(90.0),
            90.0 + FULL_RECHECK_MIN_S
        ));
        assert!(recheck_no_gain(false, None, 5.0));
        // A NaN clock never suppresses the check.
        assert!(recheck_no_gain(false, Some(f64::NAN), 100.0));
    }

    #[test]
    fn the_full_search_runs_without_a_warm_start_on_a_recheck_and_when_it_is_old() {
        assert!(full_search_due(false, false, Some(99.0), 100.0, 300.0));
        assert!(full_search_due(true, true, Some(99.0), 100.0, 300.0));
        assert!(!full_search_due(true, false, Some(99.0), 100.0, 300.0));
        assert!(full_search_due(true, false, Some(99.0), 399.0, 300.0));
        // 0: never for its age.
        assert!(!full_search_due(true, false, Some(0.0), 1e6, 0.0));
        assert!(full_search_due(true, false, None, 5.0, 300.0));
    }

    #[test]
    fn re_plan_noise_around_the_threshold_neither_engages_nor_drops_the_plan_each_time() {
        let min = 0.5;
        let first = Some(ReplanReason::FirstPlan);
        // Without a plan the full threshold is needed.
        assert!(matches!(
            judge_plan(&fig(10.3, 10.0), None, first, min),
            PlanDecision::NoGain { .. }
        ));
        assert!(matches!(
            judge_plan(&fig(10.6, 10.0), None, first, min),
            PlanDecision::Fly { .. }
        ));
        // Held: a re-plan for new wind that gains 0.3 W keeps flying (inside the band) ...
        let wind = Some(ReplanReason::WindSpeed { from: 8.0, to: 8.5 });
        let held = fig(10.6, 10.0);
        assert!(matches!(
            judge_plan(&fig(10.3, 10.0), Some(&held), wind, min),
            PlanDecision::Fly { .. }
        ));
        // ... one below the band stops.
        assert!(matches!(
            judge_plan(&fig(9.4, 10.0), Some(&held), wind, min),
            PlanDecision::NoGain { .. }
        ));
        // No baseline: nothing to beat.
        let bare = Figures {
            power_w: 10.0,
            baseline_w: None,
        };
        assert!(matches!(
            judge_plan(&bare, None, None, min),
            PlanDecision::NoGain { gain_w: None, .. }
        ));
    }

    #[test]
    fn a_worse_re_plan_for_the_same_conditions_never_replaces_the_flown_plan() {
        let periodic = Some(ReplanReason::Periodic);
        let held = fig(12.0, 5.0);
        let d = judge_plan(&fig(11.0, 5.0), Some(&held), periodic, 0.5);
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
                judge_plan(&fig(w, 5.0), Some(&held), periodic, 0.5),
                PlanDecision::Fly { .. }
            ));
        }
        // New conditions: the old figure is for other conditions, the new plan is flown.
        let sun = Some(ReplanReason::Sun {
            from: 90.0,
            to: 60.0,
        });
        assert!(matches!(
            judge_plan(&fig(11.0, 5.0), Some(&held), sun, 0.5),
            PlanDecision::Fly { .. }
        ));
        // A NaN plan never replaces one.
        assert!(matches!(
            judge_plan(&fig(f64::NAN, 5.0), Some(&held), periodic, 0.5),
            PlanDecision::KeepCurrent { .. }
        ));
    }

    #[test]
    fn a_re_plan_at_dusk_is_compared_with_the_flown_plan_in_its_own_conditions() {
        // The figures of a dusk flight: the sun sinks within the re-plan thresholds, so every
        // periodic re-plan is for "the same" conditions, yet each is a little lower than the
        // plan flown (49.3 W, made when the loiter gave 0.1 W) because the loiter, the same
        // sky, lost more. They are the better plans now and are flown.
        let periodic = Some(ReplanReason::Periodic);
        let held = fig(49.3, 0.1);
        for (new_w, loiter_w) in [(49.1, -0.2), (48.9, -0.5), (48.7, -0.8)] {
            let d = judge_plan(&fig(new_w, loiter_w), Some(&held), periodic, 0.5);
            assert!(matches!(d, PlanDecision::Fly { .. }), "{new_w}: {d:?}");
        }
        // The same sky (the same baseline) and a worse optimum: kept.
        assert!(matches!(
            judge_plan(&fig(48.9, 0.1), Some(&held), periodic, 0.5),
            PlanDecision::KeepCurrent { .. }
        ));
        // The held plan carried to the new conditions, and as it is without a baseline.
        assert!((held_in_new_conditions_w(&fig(48.9, -0.5), &held) - 48.7).abs() < 1e-12);
        let bare = Figures {
            power_w: 48.9,
            baseline_w: None,
        };
        assert_eq!(held_in_new_conditions_w(&bare, &held), 49.3);
        let nan = fig(48.9, f64::NAN);
        assert_eq!(held_in_new_conditions_w(&nan, &held), 49.3);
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
        margin_m: 2.0,
        lift_m: 0.0,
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
            margin_m: 2.4,
            lift_m: 0.3,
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
        // A floor margin that grew beyond MARGIN_REPLAN_M re-plans; one that shrank does not.
        let m = Conditions { margin_m: 2.6, ..C };
        assert!(matches!(
            replan_reason(Some(&C), &m, false, 0, &TH),
            Some(ReplanReason::FloorMargin { .. })
        ));
        let m = Conditions { margin_m: 0.5, ..C };
        assert_eq!(replan_reason(Some(&C), &m, false, 0, &TH), None);
        // A pull-out lift beyond MARGIN_REPLAN_M re-plans, and for new conditions (the higher
        // plan is flown although it gains less).
        let l = Conditions { lift_m: 1.5, ..C };
        let r = replan_reason(Some(&C), &l, false, 0, &TH);
        assert!(matches!(r, Some(ReplanReason::PullOutLift { .. })), "{r:?}");
        assert!(!r.map(|r| r.same_conditions()).unwrap_or(true));
    }

    #[test]
    fn a_pull_out_stop_lifts_the_plan_by_its_shortfall_and_the_lift_decays() {
        // Predicted pull-out 4.2 m under a 4.6 m floor: lifted by 0.4 + 1 m.
        let l = lift_after_pull_out_stop(0.0, 0.0, 100.0, 4.6, 4.2);
        assert!((l - 1.4).abs() < 1e-9, "{l}");
        // A second stop 60 s later adds to what is left of the first.
        let l2 = lift_after_pull_out_stop(l, 100.0, 160.0, 4.6, 4.5);
        let left = pull_out_lift_m(l, 100.0, 160.0);
        assert!(left < l && left > 0.9 * l);
        assert!((l2 - (left + 0.1 + PULL_OUT_LIFT_STEP_M)).abs() < 1e-9);
        // Halved after the half-life, capped, never negative or NaN.
        assert!((pull_out_lift_m(2.0, 0.0, PULL_OUT_LIFT_HALF_LIFE_S) - 1.0).abs() < 1e-9);
        assert_eq!(
            lift_after_pull_out_stop(7.9, 0.0, 0.0, 10.0, 0.0),
            PULL_OUT_LIFT_MAX_M
        );
        assert_eq!(pull_out_lift_m(f64::NAN, 0.0, 1.0), 0.0);
        assert_eq!(
            lift_after_pull_out_stop(0.0, 0.0, 0.0, 4.6, f64::NAN),
            PULL_OUT_LIFT_STEP_M
        );
        assert_eq!(pull_out_lift_m(3.0, 10.0, 5.0), 3.0);
    }
}
