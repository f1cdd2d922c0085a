"""Inspection of what URMA learned: embodiment and joint-description latents."""
