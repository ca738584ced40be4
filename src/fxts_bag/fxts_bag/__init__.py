"""The bag tools of fxts: the MCAP recorder, repair, replay, topic inspection and the live view."""
