"""Figures. Every function returns a matplotlib Figure; :func:`save_figure` writes it
atomically (a half-written file never replaces a good one).

common.py  file names, saving, colours, the page frame (title, caption, shading, Modi strip)
plots.py   a replay, the heading layout, the noise/mean-filter/calibration/bar/optimisation plots
tables.py  text pages and tables whose font is fitted to their cells
thesis.py  one function per reproduced thesis figure (TITLES, abb8 … abb45_46)
"""

from .common import (COLORS, FIGURE_SUFFIXES, MODE_COLORS, add_caption, check_figure_path, color_of, finish,
                     modi_strip, new_figure, relative, save_figure, shade, tight)
from .plots import (bar_figure, calibration_figure, gyro_drift_figure, heading_figure, mean_filter_figure,
                    motor_noise_figure, optimisation_figure, replay_figure)
from .tables import MAX_LINE_STRETCH, MAX_TABLE_FONT, MIN_TABLE_FONT, fill_table, table_overflow, table_page, text_page
from .thesis import (TITLES, abb8, abb12_13, abb15_16, abb17_18, abb30, abb31, abb32, abb33, abb34, abb35, abb37,
                     abb38, abb39, abb40, abb41_42, abb44, abb45_46)

__all__ = ["COLORS", "FIGURE_SUFFIXES", "MAX_LINE_STRETCH", "MAX_TABLE_FONT", "MIN_TABLE_FONT", "MODE_COLORS", "TITLES",
           "abb8", "abb12_13", "abb15_16", "abb17_18", "abb30", "abb31", "abb32", "abb33", "abb34", "abb35", "abb37",
           "abb38", "abb39", "abb40", "abb41_42", "abb44", "abb45_46", "add_caption", "bar_figure",
           "calibration_figure", "check_figure_path", "color_of", "fill_table", "finish", "gyro_drift_figure",
           "heading_figure", "mean_filter_figure", "modi_strip", "motor_noise_figure", "new_figure",
           "optimisation_figure", "relative", "replay_figure", "save_figure", "shade", "table_overflow", "table_page",
           "text_page", "tight"]
