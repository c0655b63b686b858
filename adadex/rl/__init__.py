"""adadex.rl"""
