"""Behaviour-cloning distillation of expert demonstrations into URMA."""
