"""Headless rendering: the top-down map and the evaluation MP4 (imported only when
something is rendered).
"""
