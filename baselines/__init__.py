"""Learned comparison baselines: SVM, kNN, PatternNet and the hybrid LSTM-FNN.

This package imports :mod:`fdi`; :mod:`fdi` never imports it.
"""
