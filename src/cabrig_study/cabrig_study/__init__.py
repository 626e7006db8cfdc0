"""cabrig_study: the thesis study, its graph launcher and runner, and the offline twin."""
