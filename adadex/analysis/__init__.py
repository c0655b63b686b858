"""adadex.analysis"""
