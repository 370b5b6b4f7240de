"""fieldtrack's edge: the command line, the viser workbench and Rerun logging.

Everything numerical lives in ``tracker_core``; this package only adapts it to people
(browser, terminal) and to files.
"""
