"""Human in the loop: joystick node (evdev, keyboard, script) and the mixed-initiative law."""
