"""adadex.skills"""
