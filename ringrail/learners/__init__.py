"""Learners from imperfect demonstrations (plain arrays; never imports MuJoCo)."""
