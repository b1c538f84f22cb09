//! Placeholder: the optimiser issue fills this module.
