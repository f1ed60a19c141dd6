function [Ma, ML, MV, dML] = sr_anatomy(k, M, Jo)
% SR_ANATOMY  Rotated anatomy matrix, muscle lengths/velocities and their angle derivatives.
%   [Ma, ML, MV] = sr_anatomy(k, M);  [Ma, ML, MV, dML] = sr_anatomy(k, M, Jo)
%   M (n x 35) legacy anatomy matrix: M(i,1) = number of points k; slot s = 0..7 (origin,
%   terminal, node1..node6) at columns 2+4s..4+4s (x, y, z) and 5+4s (body, 0-based);
%   the geometric path is origin, node1, ..., node(k-2), terminal.
%   Ma: M with every used point replaced by R_b p + O_b. ML: polyline length; MV = d ML/dt
%   = sum over segments of (v_end - v_start) . u (u the unit vector start -> end).
%   dML (n x 18) = d ML / d theta = sum over segments of u' (J_end - J_start), J the points'
%   Jacobians (sr_point_jacobian; Jo from sr_jacobians) -- the moment arms, Q = -T dML.
n = size(M, 1);
Ma = M; ML = zeros(n, 1); MV = zeros(n, 1);
want_d = nargin > 2 && nargout > 3;
dML = zeros(n, 18);
for i = 1:n
  np = M(i, 1);
  P = zeros(3, np); bodies = zeros(1, np);
  for s = 0:np-1
    P(:, s+1) = M(i, 2+4*s:4+4*s).';
    bodies(s+1) = M(i, 5+4*s);
  end
  [pos, vel] = sr_points(k, P, bodies);
  for s = 0:np-1
    Ma(i, 2+4*s:4+4*s) = pos(:, s+1).';
  end
  order = [1, 3:np, 2];                       % geometric order of the slots (1-based)
  d = pos(:, order(2:end)) - pos(:, order(1:end-1));
  dv = vel(:, order(2:end)) - vel(:, order(1:end-1));
  len = sqrt(sum(d .^ 2, 1));                 % not norm/abs: complex-step safe
  ML(i) = sum(len);
  MV(i) = sum(sum(dv .* d, 1) ./ len);
  if want_d
    for s = 1:np-1
      a = order(s); e = order(s+1);
      Je = sr_point_jacobian(k, Jo, P(:, e), bodies(e));
      Ja = sr_point_jacobian(k, Jo, P(:, a), bodies(a));
      dML(i, :) = dML(i, :) + (d(:, s) / len(s)).' * (Je - Ja);
    end
  end
end
end
