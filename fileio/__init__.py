"""File helpers shared by the station and calibration packages (a leaf: no project imports)."""
