function J = sr_point_jacobian(k, Jo, p, b)
% SR_POINT_JACOBIAN  d(position in N)/d theta (3 x 18) of the body-fixed point p of body b
% (0-based; 6 = pelvis, which never moves): the origin's Jacobian Jo(:,:,b+1) (sr_jacobians)
% plus dR_b/dq_k p in body b's own columns.
J = zeros(3, 18);
if b == 6, return; end
J = Jo(:, :, b+1);
for q = 1:3
  J(:, 3*b+q) = J(:, 3*b+q) + k.dRdq(:, :, q, b+1) * p;
end
end
