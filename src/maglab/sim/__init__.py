"""The nonlinear digital twin: sampled-data simulation of a rig with its driver, sensor, converters and a
discrete controller; scenarios from TOML; metrics, time series and plots."""
