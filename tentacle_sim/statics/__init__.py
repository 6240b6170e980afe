"""Quasi-static analysis: equilibria and their stability, and the adaptive load ramp that reaches
them from rest (`equilibrium`), the static response to a field, sweeps and critical fields
(`field_response`), and sweeps over designs (`design_sweep`). Above `chain/`."""
