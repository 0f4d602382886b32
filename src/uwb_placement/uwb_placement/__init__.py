"""UWB anchor placement: the TDOA accuracy bound with NLOS bias, the placement optimizer,
RMSE heatmaps, a service node and a CLI.
"""
