function [pos, vel] = sr_points(k, P, bodies)
% SR_POINTS  Positions and velocities in N of body-fixed points.
%   P (3 x n) body-fixed coordinates (m), bodies (1 x n) body index 0..6 (0-based, as stored in
%   M and E). pos = R_b p + O_b, vel = dR_b p + dO_b.
n = size(P, 2);
pos = zeros(3, n); vel = zeros(3, n);
for j = 1:n
  b = bodies(j) + 1;
  pos(:, j) = k.R(:, :, b) * P(:, j) + k.O(:, b);
  vel(:, j) = k.dR(:, :, b) * P(:, j) + k.dO(:, b);
end
end
