"""adadex.deploy"""
