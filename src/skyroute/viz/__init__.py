"""Plotting (matplotlib loads only inside this subpackage)."""
