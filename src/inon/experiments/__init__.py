"""Experiments: each paper table as rows of data, run by one loop, written as JSON and markdown."""
