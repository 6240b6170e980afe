"""Magnetic fields and their sources, independent of the tentacle.

- `sources`: the field-source interface, constant fields and the seeded field error;
- `sequences`: time-varying fields (keyframes, rotating fields, sums);
- `dipoles`: the point-dipole field, gradient and pair-interaction kernels;
- `external`: external permanent magnets and coils as field sources;
- `reach`: checks that an external magnet stays outside the tentacle's reach.

Above `design/` and `geometry/`; the loads these fields put on the chain live in `chain/`.
A new field source is one class with ``field(t)`` and ``gradient(t)`` in `sources` or `external`.
"""
