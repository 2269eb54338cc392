"""sim/ardupilot"""
