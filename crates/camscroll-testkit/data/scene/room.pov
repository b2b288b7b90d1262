// camscroll accuracy benchmark: the paper's experiment (Davanzo et al. 2008, section 4.1).
// A cube and a sphere (diffuse colours) on a floor before a background wall, photographic
// textures on wall and floor, the camera translating on a closed rectangle, always looking
// perpendicular to the plane of its path (pure translation).
//
// Rendered by bench/render.sh as an animation: frame_number 0..99 gives the camera position.
// Declared on the command line (Declare=...): Speed (units per frame), Leg (frames per side).
#version 3.7;
global_settings { assumed_gamma 1.0 }

#ifndef (Speed) #declare Speed = 0.0433; #end
#ifndef (Leg) #declare Leg = 25; #end
// Variant 1 is a check scene that no setting was tuned on: other photographs, objects moved.
#ifndef (Variant) #declare Variant = 0; #end
#declare WallZ = 6;

// The rectangle: right, down, left, up, Leg frames each, back to the start.
#declare N = frame_number;
#declare Side = int(N / Leg);
#declare T = N - Side * Leg;
#declare D = Leg * Speed;
#switch (Side)
  #case (0) #declare CX = T * Speed;     #declare CY = 0;              #break
  #case (1) #declare CX = D;             #declare CY = -T * Speed;     #break
  #case (2) #declare CX = D - T * Speed; #declare CY = -D;             #break
  #else     #declare CX = 0;             #declare CY = -D + T * Speed; #break
#end
// The rectangle's top edge is 0.5 above the origin, so that the camera stays above the floor.
#declare CY = CY + 0.5;

camera {
  perspective
  location <CX, CY, 0>
  direction z
  right x * image_width / image_height
  up y
  angle 60
}

light_source { <3, 5, -4> color rgb 1.0 }
light_source { <-4, 3, -2> color rgb 0.45 shadowless }

#if (Variant = 1)
  #declare WallPhoto = "astronaut.pgm";
  #declare WallScale = <7.7, 7.7, 1>;
  #declare WallShift = <-3.3, -3.6, 0>;
  #declare FloorPhoto = "brick.pgm";
  #declare CubeAt = <1.2, -0.8, 3.2>;
  #declare SphereAt = <-1.4, -0.65, 4.6>;
#else
  #declare WallPhoto = "chelsea.pgm";
  #declare WallScale = <10.5, 7.0, 1>;
  #declare WallShift = <-4.7, -3.54, 0>;
  #declare FloorPhoto = "gravel.pgm";
  #declare CubeAt = <-0.9, -0.8, 3.5>;
  #declare SphereAt = <1.5, -0.65, 4.4>;
#end

// Background wall: one photographic print covering the visible wall, so that it has texture at
// every resolution of the sweep (chelsea, CC0, by Stefan van der Walt; the check scene: NASA's
// astronaut, public domain; both via scikit-image).
plane {
  z, WallZ
  pigment { image_map { pgm WallPhoto interpolate 2 once } scale WallScale translate WallShift }
  finish { ambient 0.25 diffuse 0.75 }
}

// Floor: CC0 photographs (CC0Textures Gravel04; the check scene: Bricks25; via scikit-image).
plane {
  y, -1.25
  pigment { image_map { pgm FloorPhoto interpolate 2 } scale 3.0 rotate x * 90 }
  finish { ambient 0.25 diffuse 0.75 }
}

// Near objects in plain diffuse colours, as in the paper.
box {
  <-0.45, -0.45, -0.45>, <0.45, 0.45, 0.45>
  rotate y * 35
  translate CubeAt
  pigment { color rgb <0.75, 0.15, 0.1> }
  finish { ambient 0.2 diffuse 0.8 }
}
sphere {
  SphereAt, 0.6
  pigment { color rgb <0.15, 0.3, 0.8> }
  finish { ambient 0.2 diffuse 0.8 }
}
