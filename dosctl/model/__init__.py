"""The model: the plant, its lossy channel, the protocols, the operator's design (Secs. II-III)."""
