"""Pipe work: the catalogue, generated pipes and elbows, rounding, cut lists, PCF, ports."""
