"""tentacle_sim: MuJoCo simulation of magnetically actuated, fibre-reinforced soft tentacles."""

__version__ = "0.1.0"
