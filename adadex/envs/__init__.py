"""adadex.envs"""
