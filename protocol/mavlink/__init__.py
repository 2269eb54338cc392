"""protocol/mavlink"""
