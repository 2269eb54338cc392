"""sim/truth"""
