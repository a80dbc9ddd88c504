"""Evaluation: Table I and the scene table on pairs, beside the chance and classical (SIFT + RANSAC) rows; the flights' network view."""
