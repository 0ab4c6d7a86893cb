"""Micro-iBB host tools: the native log (log.py), sensor scale tables (sensors.py), importers."""
