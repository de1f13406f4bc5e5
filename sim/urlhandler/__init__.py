"""pyserial URL handlers of the simulation (found through the `mrl_ssl_stack.serial_urls` entry point)."""
