"""adadex.rewards"""
