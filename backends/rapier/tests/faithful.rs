//! The faithful twin in Rapier.
mod faithful_figures;
