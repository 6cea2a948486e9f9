"""LOGO: sparse-reward reinforcement learning guided by a behavior policy or demonstrations."""

__version__ = '0.1.0'
