"""The analysis of fxts (no ROS): scenarios, summaries, the safety verdict, plots and reports, the single-process loop, sweeps and studies."""
