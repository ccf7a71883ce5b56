"""Tire models. ``GimTire``: Gim's analytical (brush) tire, MSC Adams "UA tire"."""

from .gim import GimTire, TireResult

__all__ = ['GimTire', 'TireResult']
