//! Placeholder: the mission-analysis issue fills this module.
