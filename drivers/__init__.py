# portable: the hardware drivers shared by the robot image and the board image
